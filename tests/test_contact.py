"""Predicted drapes resolved against their bodies (garment_ops.learn.contact): on real
predictions of trained models, no vertex stays more than 2 mm inside the body (scored with
the simulator's own signed distance), vertices away from the body do not move, edges keep
their lengths; the service returns resolved drapes; bad input is one clear error."""

from __future__ import annotations

import numpy as np
import pytest

from garment_ops.body import make_body
from garment_ops.drape.quality import mesh_edges, signed_distance
from garment_ops.errors import GarmentError, MeshError

pytest.importorskip("torch")

DEPTH = 0.002
"""A vertex deeper than this inside the body penetrates (the simulator's Tolerances)."""


def inside_share(verts: np.ndarray, betas) -> float:
    body = make_body(betas)
    return float(np.mean(signed_distance(verts, body.verts, body.faces) < -DEPTH))


@pytest.fixture(scope="module")
def predictions(serve_registry):
    """{type: (model, predicted drapes (n, V, 3) from the true parameters, betas (n, 10),
    the samples)} of the registry's trained skirt and kimono models on their store's designs."""
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.model import GarmentModel

    out = {}
    for t, d in serve_registry["dirs"].items():
        model = GarmentModel.load(d)
        rows = index_store(serve_registry["store"], t).part("all")[:12]
        s = read_samples(serve_registry["store"], t, rows)
        out[t] = (model, model.from_params(s.params, s.material, s.betas), s.betas, s)
    return out


def test_real_predictions_leave_the_body_and_keep_their_shape(predictions):
    before = []
    for t, (model, pred, betas, _) in predictions.items():
        edges = mesh_edges(model.template.faces)
        changes = []
        after, reports = model.resolve_contact(pred, betas)
        assert after.shape == pred.shape and np.isfinite(after).all()
        for p, a, b, rep in zip(pred, after, betas, reports):
            body = make_body(b)
            sd = signed_distance(p, body.verts, body.faces)
            before.append(float(np.mean(sd < -DEPTH)))
            assert inside_share(a, b) < 0.005 and rep.inside_after == 0, (t, rep)
            move = np.linalg.norm(a - p, axis=1)
            far = sd > 0.05  # beyond the contact band of every body part
            assert move[far].max(initial=0.0) < 1e-3, t
            l0 = np.linalg.norm(p[edges[:, 0]] - p[edges[:, 1]], axis=1)
            l1 = np.linalg.norm(a[edges[:, 0]] - a[edges[:, 1]], axis=1)
            changes.append(np.abs(l1 / l0 - 1.0)[l0 > 0.01])
        # edges of 1 cm or more, over the type's drapes: an edge that spans a deep penetration
        # changes (these small models put up to ~20 % of a drape inside), so few, not none
        # (candidate models on a store of another seed: p99 <= 0.05, benchmarks/bench_contact.py)
        change = np.concatenate(changes)
        assert np.percentile(change, 99) < 0.25 and np.mean(change > 0.3) < 0.02, (t, np.percentile(change, 99))
    # the test means something: these predictions did pass through their bodies
    assert np.mean(before) > 0.005 and max(before) > 0.03, before


def test_a_drape_outside_its_body_is_left_alone(predictions):
    from garment_ops.learn.contact import body_surface, resolve_contact

    model, pred, betas, _ = predictions["skirt"]
    lifted = pred[0] + np.array([0.0, -1.0, 0.0])  # a metre in front of the body
    out, rep = resolve_contact(lifted, model.template.faces, body_surface(betas[0]))
    assert np.array_equal(out, lifted) and rep.moved == 0 and rep.max_depth_before_mm == 0.0


@pytest.mark.parametrize("verts, needle", [
    (np.full((866, 3), np.nan), "NaN"),
    (np.zeros((866, 2)), "(n, 3)"),
    (np.zeros((0, 3)), "(n, 3)"),
    ("not a mesh", "numbers"),
])
def test_bad_drapes_are_one_clear_error(predictions, verts, needle):
    model, pred, betas, _ = predictions["skirt"]
    with pytest.raises(MeshError) as e:
        model.resolve_contact(verts, betas[0])
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_bad_bodies_and_faces_are_one_clear_error(predictions):
    from garment_ops.learn.contact import body_surface, resolve_contact

    model, pred, betas, _ = predictions["skirt"]
    with pytest.raises(GarmentError, match="betas"):
        model.resolve_contact(pred[0], [5.0] * 10)
    with pytest.raises(MeshError, match="batch"):
        model.resolve_contact(pred[:2], betas[0])
    with pytest.raises(MeshError, match="faces index"):
        resolve_contact(pred[0], model.template.faces + len(pred[0]), body_surface(betas[0]))


def test_the_served_drape_does_not_pass_through_the_body(service, predictions):
    from test_serve import call

    model, pred, betas, s = predictions["skirt"]
    share = [inside_share(p, b) for p, b in zip(pred, betas)]
    k = int(np.argmax(share))  # the design whose raw prediction is deepest inside
    names = [sp["name"] for sp in model.space.param_specs]
    mats = [sp["name"] for sp in model.space.material_specs]
    design = {"type": "skirt", "params": dict(zip(names, map(float, s.params[k]))),
              "material": dict(zip(mats, map(float, s.material[k]))), "betas": [float(x) for x in s.betas[k]]}
    st, out, _ = call(service["url"], "v1/drape", design)
    assert st == 200, out
    v = np.asarray(out["mesh"]["vertices"])
    assert share[k] > 0.01 and inside_share(v, s.betas[k]) < 0.005, share[k]
    c = out["contact"]
    assert c["inside_before"] > 0 and c["inside_after"] == 0 and c["moved"] > 0 and c["max_depth_before_mm"] > 2.0


def test_the_penetration_depth_is_the_simulators():
    """learn may not import drape (tests/test_layout.py), so contact.py restates the depth at
    which a vertex penetrates: it must stay the simulator's quality threshold."""
    from garment_ops.drape.result import Tolerances
    from garment_ops.learn.contact import INSIDE_DEPTH_M

    assert INSIDE_DEPTH_M == Tolerances().inside_depth_m


def test_a_new_body_reuses_a_spare_bvh_and_answers_as_a_fresh_build():
    """Once the cache of 32 body surfaces evicts, a new body's surface refits the BVH of a
    surface nobody holds any more instead of building one (~0.1 ms against ~2.5 ms: every
    sketch predicts its own body); its queries equal a freshly built surface's to float32
    rounding (1.5 um measured), inside and outside the body."""
    import gc

    from garment_ops.body import collision_proxy
    from garment_ops.learn import contact as C

    rng = np.random.default_rng(7)
    for _ in range(3):
        C.body_surface(rng.uniform(-1, 1, 10))
    C._surface_of.cache_clear()
    gc.collect()
    before = sum(len(p) for p in C._SPARES.values())
    assert before > 0  # the cleared cache's surfaces are spare now
    b = rng.uniform(-1, 1, 10)
    reused = C.body_surface(b)
    assert sum(len(p) for p in C._SPARES.values()) == before - 1
    v, f = collision_proxy(make_body(np.round(b, 6)))
    with C._SPARES_LOCK:  # a fresh build: no spare to take
        saved = dict(C._SPARES)
        C._SPARES.clear()
    try:
        fresh = C.CollisionSurface(v, f)
    finally:
        with C._SPARES_LOCK:
            C._SPARES.update(saved)
    p = rng.uniform([-0.5, -0.3, 0.0], [0.5, 0.3, 1.8], (4000, 3))
    for got, want in zip(reused.query(p, 0.054), fresh.query(p, 0.054)):
        assert np.abs(got - want).max() < 1e-5
    assert (reused.query(p, 0.054)[0] < 0).sum() > 100  # points inside the body too
