"""MLflow for the learning workflows: tracking URIs, runs, the model flavour and the
registry (``garment-<type>``, aliases ``candidate`` and ``production``).

Only the workflows import this module (``garment_ops`` never imports MLflow)."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from garment_ops.dataset import store as S
from garment_ops.errors import GarmentError

MODEL_PREFIX = "garment-"
ARTIFACT = "model"
"""The model's folder inside its MLflow artifacts (``artifacts/model``)."""


def registered_name(garment_type: str) -> str:
    return f"{MODEL_PREFIX}{garment_type}"


def writable_dir_near(url: str) -> Path:
    """The folder next to a local store when it is writable, else ``./out`` (absolute).

    A folder without any write permission bits counts as read-only even for root (for
    whom ``os.access`` always says yes): a shared, read-only dataset stays untouched."""
    if not S.is_remote(url):
        parent = Path(S.normalise_url(url)).parent
        if parent.is_dir() and os.access(parent, os.W_OK) and parent.stat().st_mode & 0o222:
            return parent
    out = Path("out").resolve()
    out.mkdir(parents=True, exist_ok=True)
    return out


def resolve_uri(uri: str | None, store: str) -> str | None:
    """The tracking URI: the given one ("off" disables); default sqlite next to a local store."""
    if uri in ("off", "none", ""):
        return None
    if uri is None:
        if S.is_remote(store):
            return None
        return "sqlite:///" + str(writable_dir_near(store) / "mlflow.db")
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        raise GarmentError(f"mlflow uri {uri} is relative: give an absolute sqlite:////path/mlflow.db")
    return uri


def artifact_location(uri: str) -> str | None:
    """Absolute artifact root next to a sqlite/file tracking store (None: the server decides)."""
    if uri.startswith("sqlite:///"):
        return Path(uri[len("sqlite:///"):]).resolve().parent.joinpath("mlartifacts").as_uri()
    if uri.startswith("file:"):
        return uri.rstrip("/") + "-artifacts"
    return None


def setup(uri: str, experiment: str) -> str:
    """Point MLflow at ``uri`` and return the experiment id (created when missing)."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    mlflow.set_tracking_uri(uri)
    mlflow.set_registry_uri(uri)
    exp = mlflow.get_experiment_by_name(experiment)
    if exp is None:
        try:
            mlflow.create_experiment(experiment, artifact_location=artifact_location(uri))
        except Exception:  # created meanwhile by another run  # noqa: BLE001
            pass
        exp = mlflow.get_experiment_by_name(experiment)
    return exp.experiment_id


def flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = json.dumps(v) if isinstance(v, (list, dict)) else str(v)
    return out


def log_metrics(uri: str, run_id: str, metrics: dict, step: int | None = None) -> None:
    """Log finite numbers into a run by id (from any process: Train's rank 0 does)."""
    import time

    from mlflow.entities import Metric
    from mlflow.tracking import MlflowClient

    ts = int(time.time() * 1000)
    ms = [Metric(k, float(v), ts, int(step or 0)) for k, v in metrics.items()
          if isinstance(v, (int, float, np.floating, np.integer)) and np.isfinite(float(v))]
    if ms:
        MlflowClient(uri).log_batch(run_id, metrics=ms)


# ---------------------------------------------------------------- the model flavour


def _pyfunc_class():
    import mlflow.pyfunc

    class GarmentShapeSpace(mlflow.pyfunc.PythonModel):
        """Sketches (n, S, S) float32 (white = 1) -> params, material, betas and draped verts."""

        def load_context(self, context):
            from garment_ops.learn.model import GarmentModel

            self.model = GarmentModel.load(context.artifacts[ARTIFACT])

        def predict(self, context, model_input, params=None):
            if isinstance(model_input, dict):  # a named tensor input arrives as {"sketch": array}
                model_input = model_input["sketch"]
            x = np.asarray(model_input, np.float32)
            z = self.model.encode_sketch(x)
            preds = self.model.decode(z)
            return {"params": np.array([list(p.params.values()) for p in preds], np.float32),
                    "material": np.array([list(p.material.values()) for p in preds], np.float32),
                    "betas": np.array([p.betas for p in preds], np.float32),
                    "verts": np.stack([p.verts for p in preds]).astype(np.float32)}

    return GarmentShapeSpace


def log_model(model_dir: Path, model, register: bool) -> dict:
    """Log ``model_dir`` (a saved GarmentModel, baselines beside it) into the active run as
    a pyfunc model with a signature; register it as ``garment-<type>`` and give the new
    version the alias ``candidate``. Returns {"model_uri", "name", "version"}."""
    import mlflow
    from mlflow.models import ModelSignature
    from mlflow.tracking import MlflowClient
    from mlflow.types.schema import Schema, TensorSpec

    s = model.sketch_px
    v = model.pca.mean.size // 3
    sig = ModelSignature(
        inputs=Schema([TensorSpec(np.dtype(np.float32), (-1, s, s), "sketch")]),
        outputs=Schema([TensorSpec(np.dtype(np.float32), (-1, model.space.d_garment), "params"),
                        TensorSpec(np.dtype(np.float32), (-1, 3), "material"),
                        TensorSpec(np.dtype(np.float32), (-1, model.space.n_betas), "betas"),
                        TensorSpec(np.dtype(np.float32), (-1, v, 3), "verts")]))
    name = registered_name(model.garment_type)
    import torch

    info = mlflow.pyfunc.log_model(
        name=ARTIFACT, python_model=_pyfunc_class()(), artifacts={ARTIFACT: str(model_dir)}, signature=sig,
        pip_requirements=[f"torch=={torch.__version__.split('+')[0]}", "numpy", "scikit-image"],
        registered_model_name=name if register else None, await_registration_for=60,
    )
    out = {"model_uri": info.model_uri, "name": name, "version": None}
    if register and info.registered_model_version is not None:
        version = str(info.registered_model_version)
        client = MlflowClient()
        client.set_registered_model_alias(name, "candidate", version)
        out["version"] = version
    return out


def resolve_version(uri: str, name: str, alias: str) -> str:
    from mlflow.exceptions import MlflowException
    from mlflow.tracking import MlflowClient

    try:
        return str(MlflowClient(uri, registry_uri=uri).get_model_version_by_alias(name, alias).version)
    except MlflowException as exc:
        raise GarmentError(f"no model {name}@{alias} in the registry at {uri}: {str(exc).splitlines()[0][:200]}") from None


def download_model(uri: str, garment_type: str, alias: str = "production", version: str | None = None) -> tuple[Path, str]:
    """Download ``garment-<type>@alias`` (or a version) and return (its model folder, version)."""
    import mlflow

    setup_uri(uri)
    name = registered_name(garment_type)
    version = version or resolve_version(uri, name, alias)
    dest = Path(tempfile.mkdtemp(prefix=f"garment-{garment_type}-v{version}-"))
    local = Path(mlflow.artifacts.download_artifacts(artifact_uri=f"models:/{name}/{version}", dst_path=str(dest)))
    for cand in (local / "artifacts" / ARTIFACT, local / ARTIFACT):
        if (cand / "model.json").exists():
            return cand, version
    hits = list(local.rglob("model.json"))
    if hits:
        return hits[0].parent, version
    shutil.rmtree(dest, ignore_errors=True)
    raise GarmentError(f"{name} version {version} holds no garment model")


def setup_uri(uri: str) -> None:
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    mlflow.set_tracking_uri(uri)
    mlflow.set_registry_uri(uri)


def registered_types(uri: str, alias: str) -> list[str]:
    """Garment types with a registered model that has ``alias``."""
    from mlflow.tracking import MlflowClient

    from garment_ops.learn.config import TYPES

    client = MlflowClient(uri, registry_uri=uri)
    out = []
    for t in TYPES:
        try:
            client.get_model_version_by_alias(registered_name(t), alias)
            out.append(t)
        except Exception:  # noqa: BLE001 - not registered, or no such alias
            continue
    return out
