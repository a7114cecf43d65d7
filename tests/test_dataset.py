"""Dataset build pieces without Ray: config, seeded specs, split, store schema."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zarr")

from garment_ops.dataset import config as C  # noqa: E402
from garment_ops.dataset import specs as SP  # noqa: E402
from garment_ops.dataset import store as S  # noqa: E402
from garment_ops.dataset.info import summary  # noqa: E402
from garment_ops.dataset.samples import SampleRecord, write_sample  # noqa: E402
from garment_ops.errors import GarmentError  # noqa: E402
from garment_ops.patterns import Material, sample_params  # noqa: E402
from garment_ops.patterns import params as P  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_shipped_configs_load(path):
    cfg = C.load_config(path)
    assert set(cfg.garment_types) <= set(C.TYPES) and cfg.samples_per_type >= 1


def test_config_names_tiny_laptop_and_paper():
    names = [p.name for p in CONFIGS]
    assert any("tiny" in n for n in names)
    assert C.load_config(REPO / "configs/laptop.yaml").samples_per_type * 3 >= 200
    assert C.load_config(REPO / "configs/paper.yaml").samples_per_type == 8000


@pytest.mark.parametrize("bad", [
    {"samples_per_typ": 3},  # a typo is an error
    {"garment_types": ["dress"]},
    {"samples_per_type": 0},
    {"test_fraction": 1.5},
    {"time_budget_s": -1},
    {"body": {"mode": "smpl"}},
    {"drape": {"budget_s": 3}},
    {"resolution": "fine"},
])
def test_config_rejects_bad_values(bad):
    with pytest.raises(GarmentError):
        C.from_dict(bad)


def test_overrides_replace_fields(tmp_path):
    f = tmp_path / "c.json"
    f.write_text('{"samples_per_type": 3, "store": "a.zarr"}')
    cfg = C.load_config(f, store="s3://bucket/x.zarr", mlflow_uri=None)
    assert cfg.store == "s3://bucket/x.zarr" and cfg.samples_per_type == 3


def test_sample_seed_depends_on_seed_type_and_index_only():
    a = SP.sample_seed(0, "skirt", 5)
    assert a == SP.sample_seed(0, "skirt", 5)
    assert len({a, SP.sample_seed(1, "skirt", 5), SP.sample_seed(0, "shirt", 5), SP.sample_seed(0, "skirt", 6)}) == 4


def test_spec_is_reproducible():
    cfg = C.from_dict({"resolution": "coarse", "sketches_per_drape": 3})
    a, b = SP.make_spec(cfg, "kimono", 11), SP.make_spec(cfg, "kimono", 11)
    assert a.seed == b.seed and np.array_equal(a.betas, b.betas)
    assert np.array_equal(a.sample.parameter_vector(), b.sample.parameter_vector())
    assert np.array_equal(a.sample.mesh.rest_cm, b.sample.mesh.rest_cm)
    assert a.augment_seeds == b.augment_seeds and a.augment_seeds[0] is None and len(a.augment_seeds) == 3
    c = SP.make_spec(cfg, "kimono", 12)
    assert not np.array_equal(a.betas, c.betas)


def test_split_is_about_five_percent_and_shares_no_parameters_or_body():
    cfg = C.from_dict({})
    n = 2000
    split = SP.splits(cfg.seed, "shirt", 0, n, cfg.test_fraction)
    assert 0.03 < split.mean() < 0.07
    assert np.array_equal(split[100:200], SP.splits(cfg.seed, "shirt", 100, 200, cfg.test_fraction))
    train, test = set(), set()
    for i in range(400):
        seed = SP.sample_seed(cfg.seed, "shirt", i)
        rng = np.random.default_rng(SP.params_seed(seed))  # what random_sample draws from
        vec = tuple(P.to_vector(sample_params("shirt", rng))) + tuple(P.to_vector(P.sample(Material, rng)))
        body = tuple(SP.sample_body_betas(seed, cfg))
        (test if split[i] else train).update({("p",) + vec, ("b",) + body})
    assert test and not (train & test)


def _cfg(tmp_path, **kw):
    base = {"garment_types": ["skirt"], "samples_per_type": 3, "resolution": "coarse", "sketches_per_drape": 2,
            "sketch_size": 64, "store": str(tmp_path / "ds.zarr")}
    base.update(kw)
    return C.from_dict(base)


def test_store_schema_one_chunk_per_sample(tmp_path):
    cfg = _cfg(tmp_path)
    assert S.prepare(cfg, cfg.store, "v-test") == {"skirt": 0}
    root = S.open_root(cfg.store)
    assert root.attrs["schema"] == S.SCHEMA and root.attrs["config"]["samples_per_type"] == 3
    assert root.attrs["code_version"] == "v-test"
    grp = root["skirt"]
    from garment_ops.patterns import template

    tpl = template("skirt", "coarse")
    assert np.array_equal(np.asarray(grp.attrs["template_faces"]), tpl.faces)
    assert np.asarray(grp.attrs["template_uv"]).shape == (tpl.n_vertices, 2)
    assert [s["name"] for s in grp.attrs["param_specs"]] == list(grp.attrs["param_names"])
    assert all({"low", "high", "unit"} <= set(s) for s in grp.attrs["param_specs"] + grp.attrs["material_specs"])
    for name in S.TASK_ARRAYS:
        arr = grp[name]
        assert arr.shape[0] == 3 and arr.chunks[0] == 1, name
        assert arr.chunks[1:] == arr.shape[1:], name
    assert grp["verts"].shape == (3, tpl.n_vertices, 3)
    assert grp["sketches"].shape == (3, 2, 64, 64)
    assert (grp["status"][:] == S.PENDING).all()


def test_store_grows_and_refuses_another_config(tmp_path):
    cfg = _cfg(tmp_path)
    S.prepare(cfg, cfg.store, "v")
    grp = S.open_root(cfg.store, "r+")["skirt"]
    write_sample(grp, 1, SampleRecord(S.FAILED, "timeout", 42, stats={"frames": 7}))
    assert S.prepare(cfg.replace(samples_per_type=5), cfg.store, "v") == {"skirt": 3}
    grp = S.open_root(cfg.store)["skirt"]
    assert grp["status"].shape == (5,) and grp["verts"].shape[0] == 5
    assert list(grp["status"][:]) == [0, 2, 0, 0, 0]
    assert grp.attrs["reason_codes"][int(grp["reason"][1])] == "timeout"
    assert np.array_equal(grp["split"][:], SP.splits(cfg.seed, "skirt", 0, 5, cfg.test_fraction))
    with pytest.raises(GarmentError, match="seed"):
        S.prepare(cfg.replace(seed=7), cfg.store, "v")
    info = summary(cfg.store)
    assert info["types"]["skirt"]["failed"] == 1 and info["types"]["skirt"]["failure_reasons"] == {"timeout": 1}
    assert info["totals"]["pending"] == 4 and info["bytes"] > 0
