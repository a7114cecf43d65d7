"""Which garment type a sketch shows: a multinomial logistic regression on HOG.

A designer who draws need not say what they drew: :class:`TypeClassifier` reads the
type from the sketch. It is trained beside the shape-space models on the train split of
every type of a store (every view: the clean rendering and the augmented ones), on the
same HOG descriptors as the models (:func:`garment_ops.learn.features.hog_features`),
compressed by a PCA of the training descriptors, with the L2 penalty chosen by K-fold
cross-validation on the training split (folds by drape, so the views of one drape never
sit on both sides). Like a model it records the sketch identity it learned from and
refuses sketches of another framing.

Saved as ``classifier.json`` (classes, penalty, identity, CV figures) and
``classifier.npz`` (HOG mean, PCA basis, weights): a few MB, no pickles.

Pure numpy and scipy (L-BFGS); nothing here imports torch, Ray or MLflow::

    clf = fit_classifier({"shirt": (n, A, S, S) uint8, ...}, identity)
    clf.predict_proba(images)     # (n, C), columns in clf.classes
    clf.save(DIR); TypeClassifier.load(DIR)
"""

from __future__ import annotations

import json
import time
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from garment_ops.errors import GarmentError

from .features import hog_features

__all__ = ["ClassifierConfig", "TypeClassifier", "accuracy_report", "fit_classifier", "read_training_sketches"]

FORMAT = "garment-type-classifier"
FORMAT_VERSION = 1
JSON_FILE, ARRAYS_FILE = "classifier.json", "classifier.npz"


@dataclass(frozen=True)
class ClassifierConfig:
    """How the type classifier is fitted."""

    n_components: int = 96
    """PCA components of the training HOG descriptors the regression sees (at most n - 1)."""
    penalties: tuple[float, ...] = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)
    """L2 penalties tried (on the mean cross-entropy); the best by CV accuracy, ties to the larger."""
    folds: int = 5
    """Cross-validation folds over the training drapes (all views of a drape in one fold)."""
    max_iter: int = 300
    """L-BFGS iterations per fit."""
    seed: int = 0
    """Seeds the fold assignment, the randomised PCA and the subsample of ``max_drapes``."""
    max_drapes: int = 2000
    """At most this many training drapes per type (a seeded subsample): the fit's time and
    memory stay bounded on a large store (measured: 1,157 drapes, 3 views each, ~13 s)."""


@dataclass
class TypeClassifier:
    """Sketch -> probabilities of each garment type: ``softmax(((hog - mean) @ basis.T) / scale @ W + b)``."""

    classes: tuple[str, ...]
    mean: np.ndarray
    """(6084,) float32: mean HOG descriptor of the training sketches."""
    basis: np.ndarray
    """(k, 6084) float32: orthonormal PCA rows."""
    scale: float
    """One scale for every projected coordinate (their RMS over the training sketches)."""
    weights: np.ndarray
    """(k, C) float64."""
    bias: np.ndarray
    """(C,) float64."""
    penalty: float
    identity: dict
    """The sketch identity of the training sketches (:mod:`garment_ops.sketch.identity`)."""
    sketch_px: int = 224
    meta: dict = field(default_factory=dict)
    """CV accuracy per penalty, training counts, seconds."""

    # ------------------------------------------------------------ sketches
    def sketch_config(self):
        """The SketchConfig that normalises a user's sketch the way the training ones were drawn."""
        from garment_ops.sketch.identity import sketch_config_of

        return sketch_config_of(self.identity, self.sketch_px)

    def check_sketches(self, identity: Mapping | None, what: str = "these sketches") -> None:
        """Refuse sketches drawn with another framing (one clear GarmentError)."""
        if identity is not None:
            from garment_ops.sketch.identity import check_framing

            check_framing(identity, self.identity, what)

    # ------------------------------------------------------------ inference
    def _codes(self, hog: np.ndarray) -> np.ndarray:
        return ((np.asarray(hog, np.float32) - self.mean) @ self.basis.T).astype(np.float64) / self.scale

    def proba_from_hog(self, hog: np.ndarray) -> np.ndarray:
        """(n, 6084) HOG descriptors -> (n, C) probabilities."""
        return _softmax(self._codes(hog) @ self.weights + self.bias)

    def predict_proba(self, images: np.ndarray) -> np.ndarray:
        """(n, S, S) or (S, S) sketches (uint8 or float, white = background) -> (n, C)
        probabilities, columns in the order of :attr:`classes`."""
        s = np.asarray(images)
        if s.ndim == 2:
            s = s[None]
        if s.ndim != 3 or s.shape[-2:] != (self.sketch_px, self.sketch_px):
            raise GarmentError(f"the type classifier takes {self.sketch_px}x{self.sketch_px} sketches, got shape {s.shape}")
        return self.proba_from_hog(hog_features(s))

    def predict(self, images: np.ndarray) -> list[str]:
        """The most probable type of each sketch."""
        return [self.classes[i] for i in self.predict_proba(images).argmax(1)]

    def probabilities(self, image: np.ndarray) -> dict[str, float]:
        """One sketch -> {type: probability}."""
        p = self.predict_proba(image)[0]
        return {c: float(v) for c, v in zip(self.classes, p)}

    # ------------------------------------------------------------ save / load
    def save(self, directory: str | Path) -> Path:
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        state = {"format": FORMAT, "format_version": FORMAT_VERSION, "classes": list(self.classes),
                 "scale": float(self.scale), "penalty": float(self.penalty), "sketch_px": int(self.sketch_px),
                 "identity": self.identity, "meta": self.meta}
        (d / JSON_FILE).write_text(json.dumps(state, indent=1, default=_json_default))
        np.savez_compressed(d / ARRAYS_FILE, mean=self.mean.astype(np.float32), basis=self.basis.astype(np.float32),
                            weights=self.weights, bias=self.bias)
        return d

    @classmethod
    def load(cls, directory: str | Path) -> "TypeClassifier":
        d = Path(directory)
        try:
            state = json.loads((d / JSON_FILE).read_text())
            a = np.load(d / ARRAYS_FILE, allow_pickle=False)
            arrays = {k: a[k] for k in ("mean", "basis", "weights", "bias")}
        except FileNotFoundError:
            raise GarmentError(f"no type classifier at {d} ({JSON_FILE} and {ARRAYS_FILE} expected)") from None
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            why = (str(exc).splitlines() or [type(exc).__name__])[0][:200]
            raise GarmentError(f"cannot read the type classifier at {d}: {why}") from None
        if state.get("format") != FORMAT or int(state.get("format_version", 0)) > FORMAT_VERSION:
            raise GarmentError(f"{d} is not a garment type classifier of a version this code reads")
        return cls(tuple(state["classes"]), arrays["mean"], arrays["basis"], float(state["scale"]), arrays["weights"],
                   arrays["bias"], float(state["penalty"]), dict(state["identity"]), int(state["sketch_px"]),
                   dict(state.get("meta", {})))


# ---------------------------------------------------------------- fitting


def fit_classifier(sketches: Mapping[str, np.ndarray], identity: Mapping, config: ClassifierConfig | None = None
                   ) -> TypeClassifier:
    """Fit on every view of the training drapes of each type.

    sketches: {type: (n, A, S, S) uint8 or float} (A views per drape; (n, S, S) is one
    view), at least two types with at least ``config.folds`` drapes each.
    identity: the sketch identity they were drawn with.
    """
    cfg = config or ClassifierConfig()
    t0 = time.monotonic()
    classes = tuple(sorted(sketches))
    if len(classes) < 2:
        raise GarmentError(f"a type classifier needs sketches of at least two garment types, got {list(classes) or 'none'}")
    hogs, labels, groups = [], [], []
    px, offset = None, 0
    rng = np.random.default_rng([int(cfg.seed), 0xC1A5])
    for c, t in enumerate(classes):
        s = np.asarray(sketches[t])
        if s.ndim == 3:
            s = s[:, None]
        if len(s) > cfg.max_drapes:
            s = s[np.sort(rng.choice(len(s), int(cfg.max_drapes), replace=False))]
        if s.ndim != 4 or s.shape[-1] != s.shape[-2]:
            raise GarmentError(f"{t}: sketches of shape (n, A, S, S) expected, got {s.shape}")
        if len(s) < cfg.folds:
            raise GarmentError(f"{t}: {len(s)} training drape(s); the type classifier needs at least {cfg.folds}")
        px = px or int(s.shape[-1])
        if s.shape[-1] != px:
            raise GarmentError(f"{t}: sketches of {s.shape[-1]} px, the other types' are {px} px")
        n, a = s.shape[:2]
        hogs.append(hog_features(s.reshape(n * a, px, px)))
        labels.append(np.full(n * a, c))
        groups.append(np.repeat(np.arange(n), a) + offset)  # one group per drape, over all types
        offset += n
    x, y, g = np.concatenate(hogs), np.concatenate(labels), np.concatenate(groups)
    mean = x.mean(0)
    k = int(min(cfg.n_components, len(x) - 1, x.shape[1]))
    basis = _pca_basis(x - mean, k, rng)
    z = ((x - mean) @ basis.T).astype(np.float64)
    scale = float(np.sqrt(np.mean(z ** 2))) or 1.0
    z /= scale
    # folds by drape, dealt round within each type so every fold holds every type
    fold = np.empty(len(y), np.int64)
    for c in range(len(classes)):
        drapes = np.unique(g[y == c])
        order = rng.permutation(drapes)
        f_of = {d: i % cfg.folds for i, d in enumerate(order)}
        rows = np.flatnonzero(y == c)
        fold[rows] = [f_of[d] for d in g[rows]]
    # each fold walks the penalties from the largest down, each fit starting from the last
    # one's weights (a small penalty alone takes L-BFGS many more steps on separable data)
    right = {float(lam): 0 for lam in cfg.penalties}
    for f in range(cfg.folds):
        tr, te = fold != f, fold == f
        theta = None
        for lam in sorted(right, reverse=True):
            w, b = _fit_softmax(z[tr], y[tr], len(classes), lam, cfg.max_iter, theta)
            theta = np.concatenate([w.ravel(), b])
            right[lam] += int(((z[te] @ w + b).argmax(1) == y[te]).sum())
    cv = {lam: right[lam] / len(y) for lam in cfg.penalties}
    best = max(cv.items(), key=lambda kv: (kv[1], kv[0]))[0]
    w, b = _fit_softmax(z, y, len(classes), best, cfg.max_iter)
    train_acc = float(((z @ w + b).argmax(1) == y).mean())
    meta = {"config": asdict(cfg), "cv_accuracy": {f"{k:g}": v for k, v in cv.items()}, "train_accuracy": train_acc,
            "n_drapes": {t: int(len(np.unique(g[y == c]))) for c, t in enumerate(classes)},
            "n_sketches": int(len(y)), "n_components": k, "seconds": round(time.monotonic() - t0, 2)}
    return TypeClassifier(classes, mean.astype(np.float32), basis.astype(np.float32), scale, w, b, float(best),
                          dict(identity), int(px), meta)


def _pca_basis(xc: np.ndarray, k: int, rng: np.random.Generator, power: int = 3) -> np.ndarray:
    """(k, d) leading right singular vectors of centred ``xc`` (a randomised range finder;
    an exact SVD when there are few rows)."""
    if len(xc) <= 2 * (k + 10):
        return np.linalg.svd(xc.astype(np.float64), full_matrices=False)[2][:k].astype(xc.dtype)
    q = np.linalg.qr(xc @ rng.standard_normal((xc.shape[1], k + 10)).astype(xc.dtype))[0]
    for _ in range(power):
        q = np.linalg.qr(xc @ (xc.T @ q))[0]
    _, _, vt = np.linalg.svd(q.T @ xc, full_matrices=False)
    return vt[:k]


def _softmax(logits: np.ndarray) -> np.ndarray:
    e = np.exp(logits - logits.max(1, keepdims=True))
    return e / e.sum(1, keepdims=True)


def _fit_softmax(z: np.ndarray, y: np.ndarray, n_classes: int, lam: float, max_iter: int,
                 theta0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Multinomial logistic regression: mean cross-entropy + lam/2 |W|^2 (bias free), L-BFGS
    from ``theta0`` (W then b, flattened; None: zeros)."""
    from scipy.optimize import minimize

    n, k = z.shape
    onehot = np.eye(n_classes)[y]

    def loss(theta):
        w, b = theta[: k * n_classes].reshape(k, n_classes), theta[k * n_classes:]
        logits = z @ w + b
        m = logits.max(1, keepdims=True)
        lse = m[:, 0] + np.log(np.exp(logits - m).sum(1))
        p = np.exp(logits - lse[:, None])
        val = float(np.mean(lse - (logits * onehot).sum(1)) + 0.5 * lam * np.sum(w * w))
        d = (p - onehot) / n
        return val, np.concatenate([(z.T @ d + lam * w).ravel(), d.sum(0)])

    x0 = np.zeros(k * n_classes + n_classes) if theta0 is None else np.asarray(theta0, np.float64)
    res = minimize(loss, x0, jac=True, method="L-BFGS-B",
                   options={"maxiter": int(max_iter)})
    theta = res.x
    return theta[: k * n_classes].reshape(k, n_classes), theta[k * n_classes:]


# ---------------------------------------------------------------- stores and scores


def read_training_sketches(url: str, types: Sequence[str] | None = None, *, part: str = "train+val",
                           storage_options: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """({type: (n, A, S, S) uint8}, identity) of the ok samples of ``part`` of each type
    of a store (every type it has unless ``types``); only the sketch arrays are read. The
    types must share one framing (one clear GarmentError otherwise)."""
    from garment_ops.dataset import store as S
    from garment_ops.sketch.identity import check_framing, describe_framing, identity_of_store

    from .data import index_store, type_group

    url = S.normalise_url(url)
    if types is None:
        types = sorted(S.open_root(url, "r", storage_options).group_keys())
    out, ident, first = {}, None, None
    for t in types:
        rows = index_store(url, t, storage_options=storage_options).part(part)
        if len(rows) == 0:
            continue
        _, grp = type_group(url, t, storage_options)
        this = identity_of_store(dict(grp.attrs))
        if ident is None:
            ident, first = this, t
        else:
            try:
                check_framing(this, ident)
            except GarmentError:
                raise GarmentError(
                    f"the {t} sketches of {url} are drawn with the {describe_framing(this.get('framing', {}))}, its "
                    f"{first} sketches with the {describe_framing(ident.get('framing', {}))}: one type classifier "
                    f"reads one framing (re-render them with 'garment dataset resketch {url}')") from None
        out[t] = np.asarray(grp["sketches"].oindex[(np.asarray(rows, np.int64),) + (slice(None),) * 3])
    return out, ident or {}


def accuracy_report(clf: TypeClassifier, sketches: Mapping[str, np.ndarray], identity: Mapping | None = None) -> dict:
    """Accuracy of ``clf`` on the clean view (and, where a store has them, the augmented
    views) of each type's sketches: {accuracy, n, accuracy_augmented, n_augmented,
    confusion: {true type: {predicted type: count}}} (confusion of the clean views).

    sketches: {type: (n, A, S, S)}; a type the classifier does not know counts as wrong."""
    clf.check_sketches(identity, "the evaluated sketches")
    confusion: dict[str, dict[str, int]] = {}
    right = n = right_aug = n_aug = 0
    for t, s in sorted(sketches.items()):
        s = np.asarray(s)
        if s.ndim == 3:
            s = s[:, None]
        if not len(s):
            continue
        p = clf.predict_proba(s.reshape(-1, *s.shape[-2:])).argmax(1).reshape(s.shape[:2])
        names = np.asarray(clf.classes)[p]
        confusion[t] = {c: int((names[:, 0] == c).sum()) for c in clf.classes}
        right += int((names[:, 0] == t).sum())
        n += len(s)
        if s.shape[1] > 1:
            right_aug += int((names[:, 1:] == t).sum())
            n_aug += names[:, 1:].size
    return {"accuracy": right / n if n else None, "n": n,
            "accuracy_augmented": right_aug / n_aug if n_aug else None, "n_augmented": n_aug,
            "confusion": confusion, "classes": list(clf.classes)}


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")
