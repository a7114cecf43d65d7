"""The shared shape space of one garment type, top to bottom: config, normalisation,
the four mappings, the Siamese style metric, and the one model object that holds them
all with the mesh PCA (:mod:`.pca`) and the sketch features (:mod:`.features`)
(Wang et al. 2018, sections 4 and 5).

Three domains of one garment:

- **S**, a sketch: (S, S) uint8 or float image, white = background. Its features are
  ``hog`` (the fixed 6,084-d HOG of :mod:`garment_ops.sketch`, the analogue of the
  paper's fixed DenseNet features) or ``cnn`` (a small CNN trained from scratch with
  the joint loss).
- **P = (G, material, B)**: garment parameters normalised to [0, 1] by their declared
  ranges, material in log space by its ranges, betas by the body sampler's bound
  (``(B + bound) / (2 bound)``). ``p = d_G + 3 + 10`` values in [0, 1].
- **M**, the draped mesh: (V, 3) float32 metres in the template topology, compressed
  by a PCA of the training drapes (``k <= 200`` coefficients) kept inside the model.

Four mappings through a latent space L (K = 100), each a stack of *linear blocks*
(Linear -> ReLU, then the paper's BatchNorm when ``norm="batch"``); the last layer of
each mapping is a plain Linear (a ReLU there would clip negative PCA coefficients and
latent codes). The default leaves BatchNorm out and adds skip connections to blocks of
equal width: with a few hundred drapes BatchNorm made the networks memorise (see
:attr:`ModelConfig.norm`). Block counts are the
paper's: f_S2L 10, f_P2L 6, f_L2M 6, f_L2P 6, Siamese 6. Widths follow the paper except
f_S2L, whose first six blocks are ``s2l_width`` wide instead of the feature width
(6,084 x 6,084 layers would be 220 M parameters for a few hundred drapes).

Pure torch + numpy: nothing here imports Ray or MLflow.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from garment_ops.errors import GarmentError

from .features import hog_features, sketch_inputs  # noqa: F401 - hog_features: learn/train.py imports it from here
from .pca import MeshPCA, fit_pca  # noqa: F401 - fit_pca: likewise
from .networks import _build_module, _torch, direct_s2m, feature_dim, fit_sketch_pca, mlp, sketch_cnn  # noqa: F401 - re-exported

FEATURES = ("hog", "cnn")
NORMS = ("batch", "layer", "none")
MODEL_FORMAT = "garment-ops/shape-space"
MODEL_FORMAT_VERSION = 1


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the networks of one garment type's shared shape space."""

    feature: str = "hog"
    """Sketch features: "hog" (fixed 6,084-d HOG) or "cnn" (trained from scratch)."""
    latent_dim: int = 100
    """K, the dimension of the shared latent space L."""
    n_pca: int = 200
    """Mesh PCA coefficients kept (fewer when the training split is smaller)."""
    s2l_width: int = 512
    """Width of the first six blocks of f_S2L (the paper keeps its 2,208-d input width)."""
    cnn_channels: tuple[int, ...] = (16, 32, 64, 96, 128)
    """Channels of the five stride-2 convolutions of the ``cnn`` sketch encoder."""
    dropout: float = 0.0
    """Dropout after each hidden block (0: none, as in the paper)."""
    sketch_pca: int = 0
    """HOG only: the encoder sees the HOG projected on its first ``sketch_pca`` principal
    components over the training sketches, whitened (0: the raw 6,084-d HOG, the paper's
    fixed features). A few hundred drapes cannot fit a 6,084-wide first layer (3.1 M weights)."""
    s2l_dropout: float | None = None
    """Dropout after each hidden block of f_S2L only (None: ``dropout``)."""
    style_dim: int = 100
    """Dimension of the Siamese style embedding."""
    norm: str = "none"
    """Normalisation in each linear block: "batch" (the paper's BatchNorm), "layer" or "none".
    Measured on 214 training skirts: with BatchNorm the P -> L -> P path stayed at chance
    on validation (MSE 0.09 vs 1/12) and sketch -> mesh was 3.7 % on test; without it (and
    with skip connections) P -> P learnt and sketch -> mesh reached 2.8 %."""
    residual: bool = True
    """Blocks whose input and output widths agree add their input (a skip connection;
    without normalisation a 10-block plain stack trains slowly)."""
    linear_path: bool = False
    init: str = "random"
    """How the mappings start: "random" (torch's default initialisation) or "ridge" (each
    linear path at the closed-form ridge solution, the blocks' last layers at zero; see
    :mod:`garment_ops.learn.warmstart`; needs ``linear_path`` and the hog feature with
    ``sketch_pca``)."""
    """Each mapping adds a plain linear map of its input to its blocks' output, so the best
    linear map (what a ridge regression finds) is within reach and the blocks learn what it
    misses. Measured: without it P -> L -> M stayed 1.3-3x worse than a linear ridge map."""

    def __post_init__(self) -> None:
        if self.feature not in FEATURES:
            raise GarmentError(f"feature must be one of {', '.join(FEATURES)}, got {self.feature!r}")
        for name in ("latent_dim", "n_pca", "s2l_width", "style_dim"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not (1 <= v <= 8192):
                raise GarmentError(f"{name} must be an integer in [1, 8192], got {v!r}")
        ch = tuple(self.cnn_channels)
        object.__setattr__(self, "cnn_channels", ch)
        if len(ch) != 5 or any(isinstance(c, bool) or not isinstance(c, int) or not 1 <= c <= 1024 for c in ch):
            raise GarmentError(f"cnn_channels must be 5 integers in [1, 1024], got {list(ch)}")
        if self.norm not in NORMS:
            raise GarmentError(f"norm must be one of {', '.join(NORMS)}, got {self.norm!r}")
        if not isinstance(self.residual, bool):
            raise GarmentError(f"residual must be true or false, got {self.residual!r}")
        if self.init not in ("random", "ridge"):
            raise GarmentError(f"init must be random or ridge, got {self.init!r}")
        if self.init == "ridge" and not (self.linear_path and self.feature == "hog" and self.sketch_pca):
            raise GarmentError("init: ridge needs linear_path: true, feature: hog and sketch_pca > 0")
        if not isinstance(self.linear_path, bool):
            raise GarmentError(f"linear_path must be true or false, got {self.linear_path!r}")
        if not (isinstance(self.dropout, (int, float)) and 0.0 <= float(self.dropout) < 1.0):
            raise GarmentError(f"dropout must be in [0, 1), got {self.dropout!r}")
        if self.s2l_dropout is not None and not (isinstance(self.s2l_dropout, (int, float))
                                                 and 0.0 <= float(self.s2l_dropout) < 1.0):
            raise GarmentError(f"s2l_dropout must be in [0, 1) or null, got {self.s2l_dropout!r}")
        if isinstance(self.sketch_pca, bool) or not isinstance(self.sketch_pca, int) or not 0 <= self.sketch_pca <= 4096:
            raise GarmentError(f"sketch_pca must be an integer in [0, 4096], got {self.sketch_pca!r}")
        if self.sketch_pca and self.feature != "hog":
            raise GarmentError("sketch_pca applies to the hog feature only (set it to 0 for cnn)")

    @property
    def s2l_drop(self) -> float:
        return float(self.dropout if self.s2l_dropout is None else self.s2l_dropout)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["cnn_channels"] = list(self.cnn_channels)
        return d


# ---------------------------------------------------------------- normalisation of P


@dataclass(frozen=True)
class ParamSpace:
    """How P = (G, material, B) maps to [0, 1]^p, from the store's group attributes."""

    param_specs: tuple[dict, ...]
    """Garment parameters: dicts with name, low, high, unit, log (the store's ``param_specs``)."""
    material_specs: tuple[dict, ...]
    beta_bound: float
    n_betas: int = 10

    @classmethod
    def from_attrs(cls, attrs: dict) -> "ParamSpace":
        return cls(tuple(dict(s) for s in attrs["param_specs"]), tuple(dict(s) for s in attrs["material_specs"]),
                   float(attrs["beta_bound"]), len(attrs.get("beta_names", range(10))))

    @property
    def d_garment(self) -> int:
        return len(self.param_specs)

    @property
    def dim(self) -> int:
        return len(self.param_specs) + len(self.material_specs) + self.n_betas

    @property
    def names(self) -> list[str]:
        return ([s["name"] for s in self.param_specs] + [f"material.{s['name']}" for s in self.material_specs]
                + [f"b{k}" for k in range(self.n_betas)])

    def slices(self) -> dict[str, slice]:
        g, m = len(self.param_specs), len(self.material_specs)
        return {"garment": slice(0, g), "material": slice(g, g + m), "betas": slice(g + m, g + m + self.n_betas)}

    @staticmethod
    def _unit(x: np.ndarray, specs: Sequence[dict]) -> np.ndarray:
        out = np.empty_like(x, dtype=np.float64)
        for j, s in enumerate(specs):
            lo, hi = float(s["low"]), float(s["high"])
            if s.get("log"):
                out[..., j] = (np.log(x[..., j]) - math.log(lo)) / (math.log(hi) - math.log(lo))
            else:
                out[..., j] = (x[..., j] - lo) / (hi - lo)
        return out

    @staticmethod
    def _value(u: np.ndarray, specs: Sequence[dict]) -> np.ndarray:
        out = np.empty_like(u, dtype=np.float64)
        for j, s in enumerate(specs):
            lo, hi = float(s["low"]), float(s["high"])
            if s.get("log"):
                out[..., j] = np.exp(math.log(lo) + u[..., j] * (math.log(hi) - math.log(lo)))
            else:
                out[..., j] = lo + u[..., j] * (hi - lo)
        return out

    def normalise(self, params: np.ndarray, material: np.ndarray, betas: np.ndarray) -> np.ndarray:
        """(n, d_G), (n, 3), (n, 10) in their units -> (n, p) in [0, 1] (float64)."""
        params, material, betas = (np.atleast_2d(np.asarray(a, np.float64)) for a in (params, material, betas))
        b = (betas + self.beta_bound) / (2.0 * self.beta_bound)
        return np.concatenate([self._unit(params, self.param_specs), self._unit(material, self.material_specs), b], 1)

    def denormalise(self, unit: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, p) -> (params (n, d_G), material (n, 3), betas (n, 10)), clipped to the valid box."""
        u = np.clip(np.atleast_2d(np.asarray(unit, np.float64)), 0.0, 1.0)
        sl = self.slices()
        betas = u[:, sl["betas"]] * 2.0 * self.beta_bound - self.beta_bound
        return self._value(u[:, sl["garment"]], self.param_specs), self._value(u[:, sl["material"]], self.material_specs), betas


# ---------------------------------------------------------------- networks


# ---------------------------------------------------------------- the model object


@dataclass
class Template:
    """The type's template topology: what a decoded mesh is drawn and textured with."""

    faces: np.ndarray
    """(F, 3) int64."""
    uv: np.ndarray
    """(V, 2) float32, metres in the fixed per-panel layout (the default pattern's)."""


@dataclass
class Prediction:
    """What a query returns, in the domains' own units."""

    params: dict
    """Garment parameter name -> value (units as ``garment params TYPE`` lists them)."""
    material: dict
    """stretch N/m, bend N*m, shear N/m."""
    betas: np.ndarray
    """(10,) body shape."""
    verts: np.ndarray
    """(V, 3) float32 metres, template topology."""
    latent: np.ndarray
    """(K,) the latent code."""


def _whitened_then(s2l, mean: np.ndarray, proj: np.ndarray):
    """x (n, 6084) float32 HOG -> s2l((x - mean) @ proj), reading only the rows of
    ``proj`` (6084, d) where some x is not 0: a line drawing's HOG is ~90 % zeros, and
    streaming the whole 9 MB projection from memory is most of a query's network time."""
    offset = mean @ proj

    def run(x):
        nz = np.flatnonzero(np.any(x != 0, axis=0))
        return s2l(x[:, nz] @ proj[nz] - offset)

    return run


class GarmentModel:
    """The shared shape space of one garment type: PCA, normalisation, networks, template.

    Built by :func:`garment_ops.learn.train.fit` (or :meth:`load`); all methods run the
    networks in eval mode without gradients, so the same input gives the same output.
    Arrays in, arrays out: ``from_sketch(image)``, ``from_params(G, material, B)``,
    ``encode``/``decode`` in L, ``style(verts)``.
    """

    def __init__(self, garment_type: str, config: ModelConfig, space: ParamSpace, pca: MeshPCA,
                 template: Template, sketch_px: int = 224, meta: dict | None = None):
        self.garment_type = garment_type
        self.config = config
        self.space = space
        self.pca = pca
        self.template = template
        self.sketch_px = int(sketch_px)
        self.meta = dict(meta or {})
        # the components are stored as float32: round them now so a saved and loaded
        # model gives exactly the outputs of this one
        pca.components = pca.components.astype(np.float32).astype(np.float64)
        self.net = _build_module(config, space.dim, pca.k, self.sketch_px)
        torch = _torch()
        # M targets are PCA coefficients divided by m_scale, so predicting the mean costs
        # as much as it does for P in [0, 1] (variance 1/12 per component).
        self.m_scale = float(math.sqrt(12.0 * max(float(np.mean(pca.variance)), 1e-20)))
        self._pca_mean = torch.tensor(np.array(pca.mean, np.float32))
        self._pca_comp = torch.tensor(np.array(pca.components, np.float32))
        self.net.eval()
        self._frozen: tuple | None = None  # (weights' version, numpy networks, tensors): _numpy_nets
        self.style_maps: dict = {}
        """Closed-form style metrics by space ({"params"|"mesh": :class:`~.stylemap.StyleMap`}): fitted at the
        end of training or by ``python -m workflows.style_map``; empty for older models."""

    # ------------------------------------------------------------ sketches
    def sketch_identity(self) -> dict:
        """What drew the sketches this model learned from (the fit framing for models
        trained before identities were recorded)."""
        from garment_ops.sketch.identity import identity_or_legacy

        return identity_or_legacy(self.meta.get("data", {}).get("sketch"), self.sketch_px)

    def sketch_config(self):
        """The SketchConfig that draws and normalises sketches the way this model learned them."""
        from garment_ops.sketch.identity import sketch_config_of

        return sketch_config_of(self.sketch_identity(), self.sketch_px)

    def check_sketches(self, identity: dict | None, what: str = "these sketches") -> None:
        """Refuse sketches drawn with another framing (one clear GarmentError)."""
        if identity is not None:
            from garment_ops.sketch.identity import check_framing

            check_framing(identity, self.sketch_identity(), what)

    # ------------------------------------------------------------ conversions
    def m_target(self, verts: np.ndarray) -> np.ndarray:
        """(n, V, 3) metres -> (n, k) float32: the M the networks learn."""
        return (self.pca.encode(verts) / self.m_scale).astype(np.float32)

    def m_to_verts(self, m: np.ndarray) -> np.ndarray:
        return self.pca.decode(np.asarray(m, np.float64) * self.m_scale)

    def m_to_verts_torch(self, m):
        """Differentiable decode: (n, k) tensor -> (n, V, 3) metres."""
        return (self._pca_mean + (m * self.m_scale) @ self._pca_comp).reshape(m.shape[0], -1, 3)

    def sketch_inputs(self, sketches: np.ndarray) -> np.ndarray:
        s = np.asarray(sketches)
        if s.ndim == 2:
            s = s[None]
        if s.ndim != 3 or s.shape[-1] != self.sketch_px or s.shape[-2] != self.sketch_px:
            raise GarmentError(f"the model takes {self.sketch_px}x{self.sketch_px} sketches, got shape {s.shape}"
                               " (normalise a drawing with garment sketch normalize first)")
        return sketch_inputs(self.config.feature, s)

    def _run(self, fn, *arrays):
        torch = _torch()
        # eval() walks every module (~10 ms a query if done each time): only when needed
        if self.net.training or any(c.training for c in self.net.children()):
            self.net.eval()
        with torch.no_grad():
            out = fn(*[torch.as_tensor(np.asarray(a, np.float32)) for a in arrays])
        return [o.numpy() for o in out] if isinstance(out, tuple) else out.numpy()

    def _numpy_nets(self) -> dict | None:
        """The eval-mode networks the sketch query runs as numpy functions (:mod:`.frozen`:
        ~0.2 ms instead of torch's ~2 ms for one row), rebuilt whenever a weight changed;
        None while the module trains or where a layer has no numpy twin (the CNN)."""
        if self.net.training or any(c.training for c in self.net.children()):
            return None
        from .frozen import NotFreezable, freeze, tensors_of, weights_version

        tensors = self._frozen[2] if self._frozen is not None else tensors_of(self.net)
        key = weights_version(tensors)
        if self._frozen is None or self._frozen[0] != key:
            nets = None
            if self.net.cnn is None:
                try:
                    nets = {k: freeze(getattr(self.net, k)) for k in ("s2l", "l2p", "l2m")}
                except NotFreezable:
                    nets = None
                if nets is not None and self.net.hog_proj is not None:
                    mean = self.net.hog_mean.detach().cpu().numpy().astype(np.float32)
                    proj = self.net.hog_proj.detach().cpu().numpy().astype(np.float32)
                    nets["s2l"] = _whitened_then(nets["s2l"], mean, proj)
            self._frozen = (key, nets, tensors)
        return self._frozen[1]

    def _predictions(self, latent: np.ndarray) -> list[Prediction]:
        nets = self._numpy_nets()
        if nets is not None:
            z = np.asarray(latent, np.float32)
            p_unit, m = nets["l2p"](z), nets["l2m"](z)
        else:
            p_unit, m = self._run(lambda z: (self.net.l2p(z), self.net.l2m(z)), latent)
        verts = self.m_to_verts(m)
        g, mat, b = self.space.denormalise(p_unit)
        gn = [s["name"] for s in self.space.param_specs]
        mn = [s["name"] for s in self.space.material_specs]
        return [Prediction(dict(zip(gn, map(float, g[i]))), dict(zip(mn, map(float, mat[i]))), b[i], verts[i], latent[i])
                for i in range(len(latent))]

    # ------------------------------------------------------------ queries
    def encode_sketch(self, sketches: np.ndarray) -> np.ndarray:
        """(n, S, S) or (S, S) sketches -> (n, K) latent codes."""
        return self.encode_features(self.sketch_inputs(sketches))

    def encode_features(self, x: np.ndarray) -> np.ndarray:
        """What :meth:`sketch_inputs` made of n sketches (HOG (n, 6084) or CNN images) ->
        (n, K) latent codes: the sketch encoder alone."""
        nets = self._numpy_nets()
        if nets is not None:
            return nets["s2l"](np.asarray(x, np.float32))
        return self._run(self.net.sketch_latent, x)

    def encode_params(self, params, material, betas) -> np.ndarray:
        """P in units ((n, d_G), (n, 3), (n, 10)) -> (n, K) latent codes."""
        return self.encode_unit(self.space.normalise(params, material, betas))

    def encode_unit(self, p_unit: np.ndarray) -> np.ndarray:
        return self._run(self.net.p2l, np.atleast_2d(p_unit))

    def encode(self, *, sketch=None, params=None, material=None, betas=None) -> np.ndarray:
        """A latent code from a sketch, or from (G, material, B)."""
        if sketch is not None:
            return self.encode_sketch(sketch)
        return self.encode_params(params, material, betas)

    def decode(self, latent: np.ndarray) -> list[Prediction]:
        """(n, K) latent codes -> a Prediction (params, material, betas, mesh) each."""
        return self._predictions(np.atleast_2d(np.asarray(latent, np.float32)))

    def from_sketch(self, image: np.ndarray) -> tuple[dict, dict, np.ndarray, np.ndarray]:
        """One (S, S) sketch -> (params, material, betas (10,), verts (V, 3) metres)."""
        p = self.from_sketches(image)[0]
        return p.params, p.material, p.betas, p.verts

    def from_sketches(self, sketches: np.ndarray) -> list[Prediction]:
        """(n, S, S) sketches -> n Predictions in one pass of the networks (the service
        batches concurrent queries through this; each answer is the one-sketch answer)."""
        return self.decode(self.encode_sketch(sketches))

    def from_params(self, params, material, betas) -> np.ndarray:
        """(G, material, B) -> draped verts (V, 3) metres, or (n, V, 3) for batches.

        ``params``/``material`` are dicts (name -> value; missing names take the defaults)
        or arrays in the declared order; betas (10,) or (n, 10)."""
        g, mat, b, single = self._coerce(params, material, betas)
        m = self._run(lambda x: self.net.l2m(self.net.p2l(x)), self.space.normalise(g, mat, b))
        v = self.m_to_verts(m)
        return v[0] if single else v

    def predicted_m(self, p_unit: np.ndarray) -> np.ndarray:
        """(n, p) unit P -> (n, k) float64: the M (scaled PCA coefficients) f_L2M(f_P2L(P)) predicts."""
        return self._run(lambda x: self.net.l2m(self.net.p2l(x)), np.atleast_2d(p_unit)).astype(np.float64)

    def resolve_contact(self, verts, betas, settings=None):
        """Predicted drape(s) moved out of their bodies: no vertex left inside (or closer
        than a 4 mm clearance to) the collision surface the simulator uses, the shape kept
        elsewhere (:mod:`garment_ops.learn.contact`). ``verts`` (V, 3) metres on ``betas``
        (10,), or (n, V, 3) on (n, 10). Returns (verts, ContactReport) or (verts, [reports])."""
        from .contact import resolve_drapes

        return resolve_drapes(verts, self.template.faces, betas, settings)

    def _coerce(self, params, material, betas):
        def vec(x, specs, what):
            if isinstance(x, dict):
                unknown = [k for k in x if k not in {s["name"] for s in specs}]
                if unknown:
                    raise GarmentError(f"unknown {what} parameter(s) {unknown}; known: {', '.join(s['name'] for s in specs)}")
                return np.array([[float(x.get(s["name"], s["default"])) for s in specs]])
            if x is None:
                return np.array([[float(s["default"]) for s in specs]])
            return np.atleast_2d(np.asarray(x, np.float64))

        single = not (isinstance(betas, np.ndarray) and betas.ndim == 2)
        g = vec(params, self.space.param_specs, self.garment_type)
        mat = vec(material, self.space.material_specs, "material")
        b = np.zeros((1, self.space.n_betas)) if betas is None else np.atleast_2d(np.asarray(betas, np.float64))
        n = max(len(g), len(mat), len(b))
        g, mat, b = (np.broadcast_to(a, (n, a.shape[1])) for a in (g, mat, b))
        for arr, specs, what in ((g, self.space.param_specs, self.garment_type), (mat, self.space.material_specs, "material")):
            if arr.shape[1] != len(specs):
                raise GarmentError(f"{what} takes {len(specs)} values, got {arr.shape[1]}")
            bad = ~np.isfinite(arr)
            if bad.any():
                raise GarmentError(f"{what} parameter {specs[int(np.argwhere(bad)[0][1])]['name']} is not a finite number")
        if b.shape[1] != self.space.n_betas or not np.isfinite(b).all():
            raise GarmentError(f"betas must be {self.space.n_betas} finite numbers")
        return g, mat, b, single and n == 1

    def style(self, verts: np.ndarray) -> np.ndarray:
        """(n, V, 3) or (V, 3) drapes -> (n, style_dim) Siamese style embeddings."""
        v = np.asarray(verts, np.float64)
        if v.ndim == 2:
            v = v[None]
        return self._run(self.net.style, self.m_target(v))

    # ------------------------------------------------------------ save / load
    def state(self) -> dict:
        """Everything but the weights, as JSON-ready values."""
        return {
            "format": MODEL_FORMAT, "format_version": MODEL_FORMAT_VERSION, "garment_type": self.garment_type,
            "config": self.config.to_dict(), "sketch_px": self.sketch_px,
            "space": {"param_specs": list(self.space.param_specs), "material_specs": list(self.space.material_specs),
                      "beta_bound": self.space.beta_bound, "n_betas": self.space.n_betas},
            "pca": {"explained": self.pca.explained, "scale": self.pca.scale, "k": self.pca.k},
            "meta": self.meta,
        }

    def save(self, directory: str | Path) -> Path:
        """Write ``model.json`` (config, normalisation, metadata), ``arrays.npz`` (PCA,
        template) and ``weights.pt`` (a state dict, loaded with ``weights_only``)."""
        torch = _torch()
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        (d / "model.json").write_text(json.dumps(self.state(), indent=1, default=_json_default))
        np.savez_compressed(d / "arrays.npz", pca_mean=self.pca.mean, pca_components=self.pca.components.astype(np.float32),
                            pca_variance=self.pca.variance, coef_lo=self.pca.coef_lo, coef_hi=self.pca.coef_hi,
                            faces=self.template.faces, uv=self.template.uv)
        torch.save(self.net.state_dict(), d / "weights.pt")
        from .stylemap import save_style_maps

        save_style_maps(self.style_maps, d)
        return d

    @classmethod
    def load(cls, directory: str | Path) -> "GarmentModel":
        """Read a model written by :meth:`save`."""
        torch = _torch()
        d = Path(directory)
        try:
            state = json.loads((d / "model.json").read_text())
        except FileNotFoundError:
            raise GarmentError(f"no model at {d} (model.json missing)") from None
        except (OSError, ValueError) as exc:
            raise GarmentError(f"cannot read the model at {d}: {exc}") from None
        if state.get("format") != MODEL_FORMAT or int(state.get("format_version", 0)) > MODEL_FORMAT_VERSION:
            raise GarmentError(f"{d} is not a garment shape-space model of a version this code reads")
        a = np.load(d / "arrays.npz")
        comps = a["pca_components"].astype(np.float64)
        pca = MeshPCA(a["pca_mean"], comps, a["pca_variance"], float(state["pca"]["explained"]),
                      float(state["pca"]["scale"]), a["coef_lo"], a["coef_hi"])
        sp = state["space"]
        space = ParamSpace(tuple(sp["param_specs"]), tuple(sp["material_specs"]), float(sp["beta_bound"]), int(sp["n_betas"]))
        cfg = ModelConfig(**{**state["config"], "cnn_channels": tuple(state["config"]["cnn_channels"])})
        model = cls(state["garment_type"], cfg, space, pca, Template(a["faces"], a["uv"]), state["sketch_px"], state["meta"])
        model.net.load_state_dict(torch.load(d / "weights.pt", map_location="cpu", weights_only=True))
        model.net.eval()
        from .stylemap import load_style_maps

        model.style_maps = load_style_maps(d)
        return model


def _json_default(x: Any):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    raise TypeError(f"not JSON: {type(x).__name__}")
