"""Style-preserving retargeting (Wang et al. 2018, section 6): carry a design to other bodies.

A design is (G, material, B): garment parameters in their units, material, and the body it
was made for. Dressing another body B' with the same G (the *naive* retarget) keeps the
numbers but not always the look, because the parameters are relative to body measurements
and the cloth falls differently on another figure. Retargeting looks for the G' whose drape
on B' looks most like the original drape on B, as a style metric E measures it (distances that
follow the HOG distances of the sketches, which are drawn at body scale: another body
legitimately changes the sketch):

    G' = argmin_{G' in T} || E(G', mat, B') - E(G, mat, B) ||

E (``metric``): "siamese", the Siamese network 𝒢 on the predicted drape 𝒢(f_L2M(f_P2L(.)))
(the paper's); "params" or "mesh", the closed-form ridge maps of :mod:`.stylemap` of P or of the
predicted mesh; "both", "siamese" and "params" side by side. T, the trust box: every garment
parameter within ``trust_radius`` of the naive G in the model's unit space (each range is 1),
inside the parameter box. The search runs there with L-BFGS-B (scipy), starting from the naive
G; material and B' stay fixed. An optional proximal term ``proximity * ||u_G' - u_G||^2`` pulls
G' towards the naive G (default 0). The objective and its gradient with respect to the garment
part of the input only are evaluated in float64 on the networks in eval mode: a hand-written
numpy backward pass through the linear blocks and their parallel linear paths (checked against
torch autograd, which remains the fallback for other block types). Each target body is its own
optimisation, so a body's result does not depend on the other bodies of the batch, and the same
input gives the same output.

What it achieves, measured (``benchmarks/bench_retarget.py --store train-v2-body.zarr``, the
candidate models of that store, its first 4 test designs x 2 new bodies per type, every drape
simulated with Newton; retargeted sketch closer in HOG to the original than the naive one's):

    ==============================  ======  ======  ======
    metric:proximity:trust_radius   shirt   skirt   kimono
    ==============================  ======  ======  ======
    siamese:0:1 (the default)       8 / 8   5 / 8   6 / 8
    params:0:0.25                   8 / 8   3 / 8   5 / 8
    mesh:0:0.25                     7 / 8   3 / 8   5 / 8
    siamese:0:0.25                  8 / 8   4 / 8   5 / 8
    both:0:0.25                     8 / 8   4 / 8   6 / 8
    ==============================  ======  ======  ======

Mean HOG distance to the original sketch (naive 6.02 / 4.94 / 5.29): siamese:0:1 5.40 / 4.77 / 4.84,
siamese:0:0.25 5.13 / 5.03 / 4.89, both:0:0.25 5.39 / 4.91 / 4.82. On the next 4 test skirts (``--offset
4``; one pair's drapes failed) siamese:0:1 and siamese:0:0.25 were both closer in 7 of 7 (mean
4.67 and 4.93 against naive 5.64): over the 15 skirt pairs 12 and 11. The trust box at 0.25 wins
no more pairs than the whole box (24 of 31 against 26 of 31), so the default is the Siamese network
on the whole box (:data:`DEFAULT_TRUST_RADIUS`), 170-375 ms of CPU per body (17-47 L-BFGS-B
iterations); ``trust_radius`` and the maps stay available.

With sketches at body scale the body change is a large, systematic part of the naive design's
HOG distance (4.9-6.0 on average against 6.9-7.6 between two typical training sketches), and the
network's correction survives simulation on most pairs; the losses are designs on bodies close to their own (naive
distance 3.5-4.1, where any change of G re-arranges folds by as much as it corrects) and one
skirt (#72) on which every metric made it worse. The closed-form maps are smoother but see
less (a linear HOG predictor explains less of a body change) and move less. On these models
the Siamese distance was not driven to zero (it fell 0.44 -> 0.31 on skirts, 0.60 -> 0.51 on
shirts), unlike what issue 21 saw with the earlier fit-framed models (1e-6 to 1e-8).

Each G' is then checked with the pattern module (``make_sample`` on B': the pattern must be
buildable and sewable); if it is not, the result falls back along the segment naive G -> G'
(bisection to the last sewable point) and records where it stopped.

Pure numpy + torch + scipy: nothing here imports Ray or MLflow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from garment_ops.errors import GarmentError, ParameterError
from garment_ops.limits import clip, echo_names

from .model import GarmentModel
from .style_paths import _Both, _NumpyPath, _TorchPath

MAX_TARGETS = 1024
"""Most target bodies one call retargets to."""
DEFAULT_MAX_ITER = 50
"""L-BFGS-B iterations per target body (measured on skirts: the distance is within 1 % of its end
value after ~30 iterations; with the tolerances below a run takes 30-60)."""
MAX_ITER_LIMIT = 10_000
FTOL = 1e-10
"""L-BFGS-B stops when the squared style distance falls by less than this fraction in an iteration."""
GTOL = 1e-8
"""... or when the largest projected gradient component is below this."""
DEFAULT_PROXIMITY = 0.0
"""Weight of the proximal term (see :func:`retarget`)."""
DEFAULT_METRIC = "siamese"
"""What "auto" minimises (chosen by the simulated check, see the module docstring; a closed-form
map falls back to "siamese" on a model that does not have it)."""
DEFAULT_TRUST_RADIUS = 1.0
"""Half-width of the trust box round the naive G, per garment parameter, in unit space (1: the whole
box). Measured in simulation (module docstring): 0.25 won no more pairs than the whole box (24 of 31
against 26 of 31 closer than naive), so the default leaves the box to the parameter ranges."""
BISECT_STEPS = 10
"""Bisection steps on naive -> G' when G' is not sewable (the stop is within 2^-10 of the segment)."""


@dataclass
class RetargetResult:
    """The design retargeted to one body B'."""

    params: dict
    """G': garment parameter name -> value, units as ``garment params TYPE`` lists them."""
    material: dict
    """Unchanged material: stretch N/m, bend N*m, shear N/m."""
    betas: np.ndarray
    """(10,) float64, the target body B'."""
    verts: np.ndarray
    """(V, 3) float32 metres: the model's predicted drape of (G', material, B') (template topology)."""
    naive_verts: np.ndarray
    """(V, 3) float32 metres: the predicted drape of the naive design (G, material, B')."""
    style_distance: float
    """|| 𝒢(G', B') - 𝒢(G, B) || in the Siamese style embedding, whose distances are trained to be
    HOG distances of the sketches divided by the median distance of two training sketches
    (``model.meta["style_hog_scale"]``): 1 is about as far apart as two typical training garments."""
    naive_style_distance: float
    """|| 𝒢(G, B') - 𝒢(G, B) ||: the naive design's distance; never below ``style_distance``."""
    iterations: int
    """L-BFGS-B iterations."""
    evaluations: int
    """Objective and gradient evaluations."""
    converged: bool
    """L-BFGS-B met its tolerance before ``max_iter``."""
    sewable: bool | None
    """The returned G' builds a sewable pattern on B' (``make_sample``); None: not checked."""
    fallback: float | None = None
    """None: the optimum was used. A number t in [0, 1): the optimum was not sewable and the
    result is naive + t (optimum - naive) in unit space (0: the naive G itself)."""
    note: str = ""
    """Why a fallback happened (the pattern module's message), empty otherwise."""
    metric: str = "siamese"
    """The style metric minimised and reported: "params", "mesh" (the closed-form maps), "siamese" or "both"."""

    def to_dict(self) -> dict:
        """JSON-ready figures (no meshes)."""
        return {
            "params": dict(self.params), "material": dict(self.material), "betas": [float(b) for b in self.betas],
            "style_distance": float(self.style_distance), "naive_style_distance": float(self.naive_style_distance),
            "iterations": int(self.iterations), "evaluations": int(self.evaluations), "converged": bool(self.converged),
            "sewable": self.sewable, "fallback": self.fallback, "note": self.note, "metric": self.metric,
        }


# ---------------------------------------------------------------- input checks


def _numbers(values: Any, specs: Sequence[dict], what: str) -> np.ndarray:
    """A dict (name -> value, missing names take defaults) or a vector in the specs' order
    -> (d,) float64, every value a finite number inside its declared range."""
    names = [s["name"] for s in specs]
    if values is None:
        out = np.array([float(s["default"]) for s in specs])
    elif isinstance(values, Mapping):
        unknown = [k for k in values if k not in names]
        if unknown:
            raise ParameterError(f"unknown {what} parameter(s) {echo_names(unknown)}; known: {', '.join(names)}")
        out = np.empty(len(specs))
        for j, s in enumerate(specs):
            v = values.get(s["name"], s["default"])
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ParameterError(f"{what} parameter {s['name']} must be a number, got {clip(v)}")
            out[j] = float(v)
    else:
        try:
            out = np.asarray(values, np.float64)
        except (TypeError, ValueError):
            raise ParameterError(
                f"{what} parameters must be a mapping of name to number or {len(specs)} numbers") from None
        if out.ndim != 1 or out.shape[0] != len(specs):
            raise ParameterError(f"{what} takes {len(specs)} values ({', '.join(names)}), got shape {out.shape}")
    for j, s in enumerate(specs):
        v, lo, hi = float(out[j]), float(s["low"]), float(s["high"])
        if not math.isfinite(v):
            raise ParameterError(f"{what} parameter {s['name']} is {v}, must be a finite number")
        tol = 1e-9 * max(1.0, abs(hi - lo))
        if v < lo - tol or v > hi + tol:
            raise ParameterError(
                f"{what} parameter {s['name']} = {v:g} is out of range [{lo:g}, {hi:g}] {s.get('unit', '')}".rstrip())
        out[j] = min(max(v, lo), hi)
    return out


def _target_betas(targets: Any) -> np.ndarray:
    """(n, 10) or (10,) target bodies -> (n, 10) float64, each inside the body box."""
    from garment_ops.body import NUM_BETAS, validate_betas

    try:
        t = np.asarray(targets, np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"target bodies must be an (n, {NUM_BETAS}) array of numbers") from None
    if t.ndim == 1:
        t = t[None]
    if t.ndim != 2 or t.shape[1] != NUM_BETAS:
        raise ParameterError(f"target bodies must be (n, {NUM_BETAS}) betas, got shape {t.shape}")
    if not 1 <= len(t) <= MAX_TARGETS:
        raise ParameterError(f"retarget to 1 to {MAX_TARGETS} bodies at once, got {len(t)}")
    for i, row in enumerate(t):
        try:
            validate_betas(row)
        except ParameterError as exc:
            raise ParameterError(f"target body {i}: {exc}") from None
    return t


def _max_iter(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= int(value) <= MAX_ITER_LIMIT:
        raise ParameterError(f"max_iter must be an integer in [1, {MAX_ITER_LIMIT}], got {clip(value)}")
    return int(value)


# ---------------------------------------------------------------- the objective


METRICS = ("auto", "params", "mesh", "siamese", "both")
"""Style metrics retargeting can minimise: a closed-form map of the model (:mod:`.stylemap`) of P
("params") or of the predicted mesh ("mesh"), the Siamese network ("siamese"), the two embeddings
"siamese" and "params" side by side ("both": squared distances add), or "auto"."""


def _metric(model: GarmentModel, metric: str) -> str:
    """The metric a call uses: "auto" is DEFAULT_METRIC (a map only when the model has it, else
    "siamese": models trained before the maps existed)."""
    if metric not in METRICS:
        raise ParameterError(f"metric must be one of {', '.join(METRICS)}, got {clip(metric)}")
    maps = getattr(model, "style_maps", {}) or {}
    if metric == "auto":
        return DEFAULT_METRIC if DEFAULT_METRIC == "siamese" or DEFAULT_METRIC in maps else "siamese"
    if metric != "siamese" and (metric if metric != "both" else "params") not in maps:
        raise ParameterError(f"this {model.garment_type} model has no {'params' if metric == 'both' else metric} style map "
                             "(fit one with python -m workflows.style_map)")
    return metric


def _style_of_design(model: GarmentModel, backend: str = "auto", metric: str = "siamese"):
    """The objective's function object of ``metric`` (resolved: "siamese", "mesh", "params" or "both"):
    backend "numpy" (fast), "torch" (reference), or "auto" (numpy where it applies)."""
    if backend not in ("auto", "numpy", "torch"):
        raise ParameterError(f"backend must be auto, numpy or torch, got {clip(backend)}")
    metric = _metric(model, metric)
    if metric == "both":
        return _Both([_style_of_design(model, backend, "siamese"), _style_of_design(model, backend, "params")])
    model.net.eval()
    if backend != "torch":
        fast = _NumpyPath.compile(model, metric)
        if fast is not None:
            return fast
        if backend == "numpy":
            raise GarmentError(
                "this model's blocks have no numpy path (LayerNorm or unknown layers): use backend torch")
    return _TorchPath(model, metric)


def _trust_box(x0: np.ndarray, radius: float) -> list[tuple[float, float]]:
    """Per garment parameter, the unit-space interval [x0 - radius, x0 + radius] inside [0, 1]."""
    return [(max(0.0, float(v) - radius), min(1.0, float(v) + radius)) for v in x0]


def _optimise(f, u_fixed: np.ndarray, g_slice: slice, target_style: np.ndarray, max_iter: int, proximity: float = 0.0,
              radius: float = 1.0):
    """L-BFGS-B on the garment part of one unit vector u_fixed (p,), from the naive G, inside
    the trust box :func:`_trust_box` (radius 1: all of [0, 1]): squared style distance +
    proximity * ||x - x_naive||^2. Returns (x (d_G,), scipy result)."""
    from scipy.optimize import minimize

    x0 = np.clip(u_fixed[g_slice], 0.0, 1.0)
    box = _trust_box(x0, radius)

    def fun(x: np.ndarray):
        u = u_fixed.copy()
        u[g_slice] = x
        loss, grad = f.loss_grad(u, g_slice, target_style)
        if proximity:
            dx = x - x0
            loss, grad = loss + proximity * float(dx @ dx), grad + 2.0 * proximity * dx
        return loss, grad

    res = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=box,
                   options={"maxiter": max_iter, "ftol": FTOL, "gtol": GTOL, "maxcor": 10})
    lo, hi = np.array([b[0] for b in box]), np.array([b[1] for b in box])
    return np.clip(res.x, lo, hi), res

# ---------------------------------------------------------------- sewability


def _sewable(model: GarmentModel, g_units: np.ndarray, material: dict, measurements, betas: np.ndarray,
             resolution: str) -> str:
    """'' when the design builds a sewable pattern on the body, else the pattern module's message."""
    from garment_ops.patterns import make_sample

    params = {s["name"]: float(v) for s, v in zip(model.space.param_specs, g_units)}
    try:
        make_sample(model.garment_type, params, measurements, material, resolution, betas=betas)
    except GarmentError as exc:
        return str(exc) or type(exc).__name__
    return ""


def _units(model: GarmentModel, x: np.ndarray) -> np.ndarray:
    """Garment part in unit space (d_G,) -> values (d_G,) in their units, clipped to the box."""
    g = model.space._value(np.clip(x, 0.0, 1.0)[None], model.space.param_specs)[0]
    lo = np.array([float(s["low"]) for s in model.space.param_specs])
    hi = np.array([float(s["high"]) for s in model.space.param_specs])
    return np.clip(g, lo, hi)


# ---------------------------------------------------------------- the entry point


def source_drape(model: GarmentModel, params, material, betas) -> np.ndarray:
    """The model's predicted drape of the source design (G, material, B): (V, 3) float32 metres."""
    g, mat, b = _checked_design(model, params, material, betas)
    return model.from_params(g, mat, b)


def _checked_design(model: GarmentModel, params, material, betas):
    from garment_ops.body import validate_betas

    what = model.garment_type
    g = _numbers(params, model.space.param_specs, what)
    mat = _numbers(material, model.space.material_specs, "material")
    try:
        b = validate_betas(betas)
    except ParameterError as exc:
        raise ParameterError(f"source body: {exc}") from None
    return g, mat, b


def retarget(model: GarmentModel, params, material, betas, targets, *, max_iter: int = DEFAULT_MAX_ITER,
             proximity: float = DEFAULT_PROXIMITY, check_sewable: bool = True, resolution: str = "coarse",
             backend: str = "auto", metric: str = "auto", trust_radius: float = DEFAULT_TRUST_RADIUS
             ) -> list[RetargetResult]:
    """Retarget the design (G, material, B) to each target body, keeping its style.

    model: the garment type's :class:`GarmentModel`.
    params: G, a dict name -> value in the units of ``garment params TYPE`` (missing names
        take the defaults) or (d_G,) values in the model's order; every value inside its range.
    material: a dict (stretch N/m, bend N*m, shear N/m; missing ones default), (3,) values,
        or None for the defaults. Kept fixed.
    betas: (10,) the source body B, inside the body box (|b_i| <= 1).
    targets: (n, 10) or (10,) target bodies B', 1 <= n <= MAX_TARGETS, each inside the box.
    max_iter: L-BFGS-B iterations per body.
    proximity: weight of a proximal term proximity * ||u_G' - u_G||^2 (unit space) added to the
        squared style distance: it keeps G' near the naive G, where the model's predictions
        are trustworthy (0: the paper's objective, the style distance alone).
    check_sewable: build each G' on its body with the pattern module (``make_sample``) and
        fall back towards the naive G when it is not sewable.
    resolution: template resolution of that check ("coarse" or "default").
    backend: how the objective's gradient is computed: "auto" (numpy where the blocks allow,
        else torch), "numpy" or "torch" (autograd on float64 copies; the reference).
    metric: the style metric (:data:`METRICS`): "auto" is :data:`DEFAULT_METRIC`; "params",
        "mesh" and "both" need the model's closed-form maps (``model.style_maps``).
    trust_radius: in (0, 1]: each garment parameter of G' stays within this much of the naive
        G in unit space (its range is 1), inside the parameter box.

    Returns one :class:`RetargetResult` per target, in order. Raises :class:`ParameterError`
    (a :class:`GarmentError`) naming the problem for unknown names, non-numbers, NaN, values
    out of range, wrong shapes or bodies outside the box.
    """
    max_iter = _max_iter(max_iter)
    if isinstance(proximity, bool) or not isinstance(proximity, (int, float)) or not 0.0 <= float(proximity) <= 1e6:
        raise ParameterError(f"proximity must be a number in [0, 1e6], got {clip(proximity)}")
    if resolution not in ("coarse", "default"):
        raise ParameterError(f"resolution must be coarse or default, got {clip(resolution)}")
    if isinstance(trust_radius, bool) or not isinstance(trust_radius, (int, float)) or not 0.0 < float(trust_radius) <= 1.0:
        raise ParameterError(f"trust_radius must be a number in (0, 1], got {clip(trust_radius)}")
    metric = _metric(model, metric)
    g, mat, b = _checked_design(model, params, material, betas)
    tb = _target_betas(targets)
    sp = model.space
    gs = sp.slices()["garment"]
    mat_dict = {s["name"]: float(v) for s, v in zip(sp.material_specs, mat)}
    f = _style_of_design(model, backend, metric)
    s0 = f.embed(sp.normalise(g[None], mat[None], b[None]))[0]
    if check_sewable:
        from garment_ops.body import make_body, measure

    out = []
    for bt in tb:
        u = sp.normalise(g[None], mat[None], bt[None])[0]
        x0 = np.clip(u[gs], 0.0, 1.0)
        x, res = _optimise(f, u, gs, s0, max_iter, float(proximity), float(trust_radius))

        def dist(xg: np.ndarray) -> float:
            uu = u.copy()
            uu[gs] = xg
            return float(np.linalg.norm(f.embed(uu)[0] - s0))

        def values(xg: np.ndarray) -> np.ndarray:
            return g.copy() if np.array_equal(xg, x0) else _units(model, xg)

        d_naive, d_opt = dist(x0), dist(x)
        if not d_opt <= d_naive:  # L-BFGS-B only accepts descent steps; a guard for NaN or rounding
            x, d_opt = x0, d_naive
        fallback, note, sewable = None, "", None
        if check_sewable:
            sewable = True
            m = measure(make_body(bt))
            msg = _sewable(model, values(x), mat_dict, m, bt, resolution)
            if msg:
                note = msg
                naive_msg = _sewable(model, g, mat_dict, m, bt, resolution) if np.any(x != x0) else msg
                if naive_msg:
                    sewable = False
                    note = f"neither the retargeted nor the naive design is sewable on this body: {msg}"
                else:
                    lo_t, hi_t = 0.0, 1.0
                    for _ in range(BISECT_STEPS):
                        mid = 0.5 * (lo_t + hi_t)
                        if _sewable(model, values(x0 + mid * (x - x0)), mat_dict, m, bt, resolution):
                            hi_t = mid
                        else:
                            lo_t = mid
                    xt = x0 + lo_t * (x - x0)
                    dt = dist(xt)
                    if dt > d_naive:
                        xt, dt, lo_t = x0, d_naive, 0.0
                    x, d_opt, fallback = xt, dt, float(lo_t)
        gu = values(x)
        verts = model.from_params(gu, mat, bt)
        naive = model.from_params(g, mat, bt)
        out.append(RetargetResult(
            {s["name"]: float(v) for s, v in zip(sp.param_specs, gu)}, dict(mat_dict), bt.copy(), verts, naive,
            d_opt, d_naive, int(res.nit), int(res.nfev), bool(res.success), sewable, fallback, note, metric))
    return out
