"""``garment train|evaluate|retrain|retarget``: the shared shape space on Ray Train, its Table 1, scheduled
retraining, style-preserving retargeting of a design to other bodies."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    from workflows.evaluate import add_eval_args  # light: Ray, torch and MLflow load when a command runs
    from workflows.retarget import add_retarget_args
    from workflows.train import add_train_args

    t = subparsers.add_parser(
        "train", help="train the shared shape space (one model per garment type) on Ray Train",
        description="Train, evaluate and register one shape-space model per garment type from a dataset store. "
        "Starts a local Ray unless --address or RAY_ADDRESS names a cluster; a stopped run resumes when the same "
        "command runs again.")
    add_train_args(t)
    t.set_defaults(handler=run_train)

    e = subparsers.add_parser(
        "evaluate", help="the paper's Table 1 for trained models on a store, with two baselines",
        description="Errors from a sketch and from parameters on a store's test (or train) split, beside the "
        "nearest-neighbour and direct sketch-to-mesh baselines.")
    add_eval_args(e)
    e.set_defaults(handler=run_evaluate)

    r = subparsers.add_parser(
        "retrain", help="grow the store, train, and promote to production only a better model",
        description="Same flags as python -m workflows.retrain.")
    r.add_argument("args", nargs=argparse.REMAINDER, help="flags of python -m workflows.retrain")
    r.set_defaults(handler=run_retrain)

    g = subparsers.add_parser(
        "retarget", help="carry a design to other bodies, keeping its look (style-preserving retargeting)",
        description="Find for each target body the garment parameters whose predicted drape is closest in style "
        "(the model's Siamese metric) to the design's drape on its own body; writes the parameters, the retargeted "
        "and the naive drapes (OBJ with UVs) per body into DIR.")
    add_retarget_args(g)
    g.set_defaults(handler=run_retarget)


def run_train(args: argparse.Namespace) -> int:
    from workflows.train import train_from_args

    return train_from_args(args)


def run_evaluate(args: argparse.Namespace) -> int:
    from workflows.evaluate import evaluate_from_args

    return evaluate_from_args(args)


def run_retrain(args: argparse.Namespace) -> int:
    from workflows.retrain import main

    return main(args.args)


def run_retarget(args: argparse.Namespace) -> int:
    from workflows.retarget import retarget_from_args

    return retarget_from_args(args)
