"""The garment-type classifier beside the shape-space models (MLflow side).

``garment train`` fits it (:mod:`garment_ops.learn.classify`, seconds) after the types
are trained when the store holds two types or more, on the train split of *every* type
in the store (``--types`` narrows the shape-space models, not what a sketch may show).
It is one model over all types, not a part of any one type's model, so it has its own
MLflow run (tag ``kind: type-classifier``) and its own registered model,
``garment-type-classifier``, with the models' aliases: a new version gets ``candidate``;
``garment studio`` and ``garment retrain`` move ``production`` with the models, so
``garment serve --alias A`` and ``garment evaluate --alias A`` take the classifier of the
same alias. In a model folder (``--model DIR``) it is ``DIR/type_classifier/``.

Only the workflows import this module (``garment_ops`` never imports MLflow).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from garment_ops.errors import GarmentError

from . import tracking as T

KEY = "type-classifier"
NAME = T.registered_name(KEY)
"""The registered model: ``garment-type-classifier``."""
ARTIFACT = "type_classifier"
"""Its folder in a run's artifacts and beside the ``<type>/`` folders of a model folder."""


def train_classifier(url: str, *, seed: int = 0, storage_options: dict | None = None, uri: str | None = None,
                     experiment_id: str | None = None, register: bool = True, beside=(), log=print) -> dict | None:
    """Fit, test (the store's test split), save (also as ``<d>/type_classifier`` for each
    folder ``d`` of ``beside``: the model folders' parents), and with ``uri`` log and
    register the classifier. None (with a line) when the store has fewer than two types
    or too few drapes of one."""
    from garment_ops.dataset import store as S
    from garment_ops.learn.classify import ClassifierConfig, accuracy_report, fit_classifier, read_training_sketches

    types = sorted(S.open_root(url, "r", storage_options).group_keys())
    train, ident = read_training_sketches(url, types, storage_options=storage_options)
    if len(train) < 2:
        log(f"type classifier: not trained (the store has {len(train)} garment type(s) with training drapes; it needs 2)")
        return None
    try:
        clf = fit_classifier(train, ident, ClassifierConfig(seed=int(seed)))
    except GarmentError as exc:  # the models are trained already: say why and go on without it
        log(f"type classifier: not trained ({str(exc).splitlines()[0]})")
        return None
    test, _ = read_training_sketches(url, types, part="test", storage_options=storage_options)
    report = accuracy_report(clf, test, ident) if test else {}
    out_dir = Path(tempfile.mkdtemp(prefix="garment-type-classifier-")) / ARTIFACT
    clf.save(out_dir)
    for d in beside:
        clf.save(Path(d) / ARTIFACT)
    cv = clf.meta["cv_accuracy"][f"{clf.penalty:g}"]
    rec = {"classes": list(clf.classes), "penalty": clf.penalty, "cv_accuracy": cv, "test": report,
           "seconds": clf.meta["seconds"], "model_dir": str(out_dir), "mlflow_run_id": None, "registered": {}}
    log(f"type classifier: {', '.join(clf.classes)} from {clf.meta['n_sketches']} training sketches in "
        f"{clf.meta['seconds']:.1f} s; penalty {clf.penalty:g} by {clf.meta['config']['folds']}-fold CV "
        f"({100 * cv:.1f} %)" + (f"; test {100 * report['accuracy']:.1f} % of {report['n']}" if report.get("n") else ""))
    if uri:
        rec.update(_log(uri, experiment_id, clf, out_dir, rec, url, register))
        if rec["registered"].get("version"):
            log(f"type classifier: registered {NAME} version {rec['registered']['version']} with alias candidate")
    return rec


def _pyfunc_class():
    import mlflow.pyfunc

    class GarmentTypeClassifier(mlflow.pyfunc.PythonModel):
        """Sketches (n, S, S) float32 (white = 1) -> (n, C) type probabilities."""

        def load_context(self, context):
            from garment_ops.learn.classify import TypeClassifier

            self.clf = TypeClassifier.load(context.artifacts[ARTIFACT])

        def predict(self, context, model_input, params=None):
            if isinstance(model_input, dict):
                model_input = model_input["sketch"]
            return self.clf.predict_proba(np.asarray(model_input, np.float32)).astype(np.float32)

    return GarmentTypeClassifier


def _log(uri, experiment_id, clf, out_dir: Path, rec: dict, url: str, register: bool) -> dict:
    import mlflow
    from mlflow.models import ModelSignature
    from mlflow.tracking import MlflowClient
    from mlflow.types.schema import Schema, TensorSpec

    T.setup_uri(uri)
    s = clf.sketch_px
    sig = ModelSignature(inputs=Schema([TensorSpec(np.dtype(np.float32), (-1, s, s), "sketch")]),
                         outputs=Schema([TensorSpec(np.dtype(np.float32), (-1, len(clf.classes)), "probabilities")]))
    with mlflow.start_run(experiment_id=experiment_id, run_name=f"type-classifier-{time.strftime('%Y%m%d-%H%M%S')}") as run:
        mlflow.set_tags({"kind": "type-classifier", "store": url, "classes": ",".join(clf.classes)})
        mlflow.log_params({"penalty": clf.penalty, "n_components": clf.meta["n_components"],
                           **T.flatten(clf.meta["config"], "config."), "sketch_framing": str(clf.identity.get("framing"))})
        metrics = {"cv_accuracy": rec["cv_accuracy"], "train_accuracy": clf.meta["train_accuracy"],
                   "fit_seconds": clf.meta["seconds"], **{f"cv_accuracy.{k}": v for k, v in clf.meta["cv_accuracy"].items()}}
        for k in ("accuracy", "accuracy_augmented"):
            if rec["test"].get(k) is not None:
                metrics[f"test.{k}"] = rec["test"][k]
        mlflow.log_metrics(metrics)
        mlflow.log_dict({k: v for k, v in rec.items() if k != "model_dir"}, "type_classifier.json")
        info = mlflow.pyfunc.log_model(name=ARTIFACT, python_model=_pyfunc_class()(), artifacts={ARTIFACT: str(out_dir)},
                                       signature=sig, pip_requirements=["numpy", "scipy"],
                                       registered_model_name=NAME if register else None, await_registration_for=60)
        out = {"mlflow_run_id": run.info.run_id, "model_uri": info.model_uri, "registered": {"name": NAME, "version": None}}
        if register and info.registered_model_version is not None:
            version = str(info.registered_model_version)
            client = MlflowClient()
            client.set_registered_model_alias(NAME, "candidate", version)
            if rec["test"].get("accuracy") is not None:
                client.set_model_version_tag(NAME, version, "test_accuracy", f"{rec['test']['accuracy']:.4f}")
            mlflow.set_tag("registered_version", version)
            out["registered"]["version"] = version
    return out


# ---------------------------------------------------------------- loading


def registered_version(uri: str, alias: str) -> str | None:
    """The version of ``garment-type-classifier@alias``; None when there is none."""
    from mlflow.tracking import MlflowClient

    try:
        return str(MlflowClient(uri, registry_uri=uri).get_model_version_by_alias(NAME, alias).version)
    except Exception:  # noqa: BLE001 - not registered, or no such alias
        return None


def load_version(uri: str, version: str):
    """Download version ``version`` into a temporary folder and load it (the folder goes)."""
    import mlflow

    from garment_ops.learn.classify import TypeClassifier

    T.setup_uri(uri)
    with tempfile.TemporaryDirectory(prefix=f"{NAME}-v{version}-") as dest:
        local = Path(mlflow.artifacts.download_artifacts(artifact_uri=f"models:/{NAME}/{version}", dst_path=dest))
        hits = sorted(local.rglob("classifier.json"))
        if not hits:
            raise GarmentError(f"{NAME} version {version} holds no type classifier")
        return TypeClassifier.load(hits[0].parent)


def in_model_dir(model_dir: str | Path) -> Path | None:
    """The classifier folder of a model folder (``DIR/type_classifier/``, or DIR itself), or None."""
    d = Path(model_dir)
    for cand in (d / ARTIFACT, d, d.parent / ARTIFACT):
        if (cand / "classifier.json").exists():
            return cand
    return None


def load(*, mlflow_uri: str | None = None, alias: str | None = None, model_dir: str | None = None):
    """(TypeClassifier, version, source) from a model folder or the registry; None when there is none."""
    from garment_ops.learn.classify import TypeClassifier

    if model_dir:
        d = in_model_dir(model_dir)
        if d is None:
            return None
        return TypeClassifier.load(d), str(int((d / "classifier.npz").stat().st_mtime)), str(d)
    if not mlflow_uri:
        return None
    alias = alias or "production"
    T.setup_uri(mlflow_uri)
    version = registered_version(mlflow_uri, alias)
    if version is None:
        return None
    return load_version(mlflow_uri, version), version, f"{NAME} version {version} (@{alias})"
