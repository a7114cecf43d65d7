"""The served models: loaded from the MLflow registry (or a model folder) at start, the
alias watched, and a moved model swapped in whole so that a request keeps the model it
started with."""

import logging
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from garment_ops.errors import GarmentError

from .config import ServeConfig

log = logging.getLogger("garment.serve")


@dataclass
class Loaded:
    """One garment type's model as a request sees it (never mutated: swapped whole)."""

    model: Any
    version: str
    source: str
    resolution: str
    faces: list
    uv: list
    directory: Path | None = None
    loaded_at: float = field(default_factory=time.time)


@dataclass
class LoadedClassifier:
    """The type classifier as a request sees it (swapped whole, like a model)."""

    model: Any
    """A :class:`garment_ops.learn.classify.TypeClassifier`."""
    version: str
    source: str
    loaded_at: float = field(default_factory=time.time)


class ModelSet:
    """The served models: loaded at start, swapped when the registry alias moves.

    ``get(type)`` returns the current :class:`Loaded`; a swap replaces the dict entry, so a
    request that already holds the old one finishes with it."""

    def __init__(self, cfg: ServeConfig):
        self.cfg = cfg
        self._models: dict[str, Loaded] = {}
        self.classifier: LoadedClassifier | None = None
        """The type classifier of the same alias (or the model folder's), None without one."""
        self._lock = threading.Lock()
        self.last_check: float | None = None
        self.last_error: str | None = None
        self.swaps = 0
        self._stop = threading.Event()
        self.reload()

    def watch(self) -> None:
        """Check the alias every ``cfg.reload_interval_s`` seconds in a daemon thread (0: never)."""
        if self.cfg.reload_interval_s and self.cfg.reload_interval_s > 0:
            threading.Thread(target=self._watch, name="garment-model-watch", daemon=True).start()

    def stop_watch(self) -> None:
        self._stop.set()

    def _watch(self) -> None:
        while not self._stop.wait(self.cfg.reload_interval_s):
            try:
                self.reload()
            except Exception as exc:  # noqa: BLE001 - keep serving; readiness says why
                self.last_error = str(exc)[:300]

    def _load_dir(self, d: Path, version: str, source: str) -> Loaded:
        from garment_ops.learn.design import model_resolution
        from garment_ops.learn.model import GarmentModel

        m = GarmentModel.load(d)
        return Loaded(m, version, source, model_resolution(m), np.asarray(m.template.faces, np.int64).tolist(),
                      np.round(np.asarray(m.template.uv, np.float64), 5).tolist(), d)

    def reload(self) -> dict:
        """Load what is missing and swap what moved; returns {type: version} now served."""
        with self._lock:
            self.last_check = time.time()
            if self.cfg.model_dir:
                self._from_dir()
            else:
                self._from_registry()
            self._classifier()
            return {t: v.version for t, v in self._models.items()}

    def _from_dir(self) -> None:
        root = Path(self.cfg.model_dir)
        dirs = [root] if (root / "model.json").exists() else sorted(p.parent for p in root.glob("*/model.json"))
        if not dirs and not self._models:
            raise GarmentError(f"no model in {root} (expected model.json, or <type>/model.json folders)")
        for d in dirs:
            stamp = str(int((d / "weights.pt").stat().st_mtime)) if (d / "weights.pt").exists() else "0"
            cur = next((v for v in self._models.values() if v.directory == d), None)
            if cur is not None and cur.version == stamp:
                continue
            new = self._load_dir(d, stamp, str(d))
            if self.cfg.types and new.model.garment_type not in self.cfg.types:
                continue
            self._swap(new.model.garment_type, new, keep_dir=True)

    def _from_registry(self) -> None:
        from workflows import tracking as T

        uri, alias = self.cfg.mlflow_uri, self.cfg.alias
        T.setup_uri(uri)
        wanted = self.cfg.types or T.registered_types(uri, alias)
        if not wanted and not self._models:
            raise GarmentError(f"no registered garment model has the alias {alias!r} in {uri}")
        errors = []
        for t in wanted:
            try:
                version = T.resolve_version(uri, T.registered_name(t), alias)
                if t in self._models and self._models[t].version == version:
                    continue
                d, version = T.download_model(uri, t, alias, version)
                self._swap(t, self._load_dir(d, version, f"{T.registered_name(t)} version {version} (@{alias})"))
            except Exception as exc:  # noqa: BLE001 - keep serving what is loaded; say why
                errors.append(f"{t}: {str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__}")
        self.last_error = "; ".join(errors) or None
        if errors and not self._models:
            raise GarmentError(f"no model could be loaded: {self.last_error}")

    def _classifier(self) -> None:
        """Load the type classifier, or swap a moved one in; a failure keeps the old one and says why."""
        from workflows import type_classifier as TC

        try:
            if self.cfg.model_dir:
                d = TC.in_model_dir(self.cfg.model_dir)
                version = str(int((d / "classifier.npz").stat().st_mtime)) if d is not None else None
            else:
                version = TC.registered_version(self.cfg.mlflow_uri, self.cfg.alias)
            if version is None or (self.classifier is not None and self.classifier.version == version):
                return
            if self.cfg.model_dir:
                clf, _, source = TC.load(model_dir=self.cfg.model_dir)
            else:
                clf, source = TC.load_version(self.cfg.mlflow_uri, version), f"{TC.NAME} version {version} (@{self.cfg.alias})"
            if self.classifier is not None:
                self.swaps += 1
                log.info("garment serve: type classifier %s replaced by %s", self.classifier.version, version)
            self.classifier = LoadedClassifier(clf, version, source)
        except Exception as exc:  # noqa: BLE001 - keep serving; readiness says why
            msg = f"type classifier: {str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__}"
            self.last_error = f"{self.last_error}; {msg}" if self.last_error else msg

    def classifier_status(self) -> dict | None:
        c = self.classifier
        return None if c is None else {"version": c.version, "source": c.source, "classes": list(c.model.classes),
                                       "alias": None if self.cfg.model_dir else self.cfg.alias, "loaded_at": c.loaded_at}

    def _swap(self, t: str, new: Loaded, keep_dir: bool = False) -> None:
        old = self._models.get(t)
        self._models[t] = new
        if old is not None:
            self.swaps += 1
            log.info("garment serve: %s model %s replaced by %s", t, old.version, new.version)
            if not keep_dir and old.directory is not None and old.directory != new.directory:
                # the download's temporary folder (the model is in memory now)
                import tempfile

                tmp = Path(tempfile.gettempdir()).resolve()
                top = next((p for p in [old.directory, *old.directory.parents]
                            if p.parent == tmp and p.name.startswith(f"garment-{t}-v")), None)
                if top is not None:
                    shutil.rmtree(top, ignore_errors=True)

    def get(self, t: str) -> Loaded:
        m = self._models.get(t)
        if m is None:
            raise NotServed(t, sorted(self._models))
        return m

    @property
    def types(self) -> list[str]:
        return sorted(self._models)

    def status(self) -> dict:
        return {t: {"version": v.version, "source": v.source, "resolution": v.resolution,
                    "alias": None if self.cfg.model_dir else self.cfg.alias, "loaded_at": v.loaded_at}
                for t, v in sorted(self._models.items())}


class NotServed(GarmentError):
    def __init__(self, t: str, served: list[str], prefix: str = ""):
        super().__init__(f"{prefix}no model is served for garment type {t!r}; served: {', '.join(served) or 'none'}")


class NoClassifier(GarmentError):
    def __init__(self, served: list[str]):
        super().__init__("no type classifier is loaded, so the garment type cannot be read from the sketch: give it "
                         f"(?type={'|'.join(served) or 'TYPE'})")
