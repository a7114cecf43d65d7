"""``garment serve``: the designers' service (API and web UI) on Ray Serve; ``garment studio``: the main job."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    from workflows.serve import add_serve_args  # light: Ray, FastAPI and torch load when it runs

    s = subparsers.add_parser(
        "serve", help="serve the designers' API and web UI (Ray Serve, 127.0.0.1 by default)",
        description="Deploy the designers' service on a local Ray (or --address) with the models of an MLflow "
        "registry alias (default production) or a model folder; prints the URL and runs until Ctrl-C.")
    add_serve_args(s)
    s.set_defaults(handler=run_serve)

    from workflows.studio import add_studio_args

    st = subparsers.add_parser(
        "studio", help="the main job: build a dataset, train, promote and serve the designers' UI",
        description="Build (or continue) a dataset on a local Ray, train the shape space on it, register and promote "
        "the models in MLflow, then serve the designers' UI on 127.0.0.1 and print its URL.")
    add_studio_args(st)
    st.set_defaults(handler=run_studio)


def run_studio(args: argparse.Namespace) -> int:
    from workflows.studio import studio_from_args

    return studio_from_args(args, end_process=True)


def run_serve(args: argparse.Namespace) -> int:
    from workflows.serve import serve_from_args

    return serve_from_args(args, end_process=True)
