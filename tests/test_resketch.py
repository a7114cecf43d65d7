"""``garment dataset resketch``: sketches re-rendered from stored drapes, nothing else touched.

The store is the synthetic one of the learning tests (real specs, bodies, template
topology; drapes placed without simulating, see ``conftest.write_synthetic_store``)
turned into a store of before the body framing: no sketch identity, and old sketches
(a flat grey, so that a resketch that draws nothing shows). One local 2-CPU Ray serves
the module; the command-line runs attach to it through RAY_ADDRESS.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("zarr")

from conftest import ctrl_c_default, local_ray, write_synthetic_store  # noqa: E402
from garment_ops.dataset import lease as L  # noqa: E402
from garment_ops.dataset import store as S  # noqa: E402
from garment_ops.dataset.resketch import MARKER, read_markers, resketch_sample  # noqa: E402
from garment_ops.errors import GarmentError  # noqa: E402
from garment_ops.sketch import SketchConfig, render_sketch, sketch_identity  # noqa: E402
from garment_ops.sketch.identity import (  # noqa: E402
    LEGACY_IDENTITY, check_complete, check_framing, framing_name, identity_of_store, is_resketching,
    resketching_identity, same_identity, sketch_config_of)

REPO = Path(__file__).resolve().parents[1]
OLD = 77
"""The old sketches' grey."""


@pytest.fixture(scope="module")
def ray_cluster():
    """A local 2-CPU Ray (conftest.local_ray)."""
    with local_ray() as address:
        yield address


@pytest.fixture(scope="module")
def legacy_store(tmp_path_factory) -> str:
    """12 skirts (every 4th failed) and 4 kimonos, fit-era: no sketch identity, grey sketches."""
    url = str(tmp_path_factory.mktemp("resketch") / "legacy.zarr")
    write_synthetic_store(url, {"skirt": 12, "kimono": 4}, failed_every=4)
    root = S.open_root(url, "r+")
    for t in root.group_keys():
        grp = root[t]
        info = dict(grp.attrs["sketches"])
        info.pop("identity")
        grp.attrs.update({"sketches": info})
        status = grp["status"][:]
        for i in np.flatnonzero(status == S.OK):
            grp["sketches"][i] = np.full(grp["sketches"].shape[1:], OLD, np.uint8)
    return url


def fresh(legacy_store: str, tmp_path: Path) -> str:
    dst = tmp_path / "ds.zarr"
    shutil.copytree(legacy_store, dst)
    return str(dst)


def snapshot(url: str) -> dict:
    """Every array (by path) and every attribute but the sketch ones."""
    root = S.open_root(url)
    out = {"root": {k: v for k, v in dict(root.attrs).items() if k != "resketches"}}
    for t in root.group_keys():
        grp = root[t]
        out[f"{t}/attrs"] = {k: v for k, v in dict(grp.attrs).items() if k != "sketches"}
        out[f"{t}/sketches.attrs"] = {k: v for k, v in dict(grp.attrs["sketches"]).items() if k != "identity"}
        for name in grp.array_keys():
            if name not in ("sketches", MARKER):
                out[f"{t}/{name}"] = np.asarray(grp[name][:])
    return out


def assert_same(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert a[k].tobytes() == b[k].tobytes(), f"{k} changed"
        else:
            assert a[k] == b[k], f"{k} changed"


def file_hashes(path: str) -> dict:
    out = {}
    for dirpath, _, files in os.walk(path):
        for f in files:
            p = os.path.join(dirpath, f)
            out[os.path.relpath(p, path)] = hashlib.sha256(Path(p).read_bytes()).hexdigest()
    return out


def expected_sketches(url: str, t: str, i: int) -> np.ndarray:
    """What a fresh build of this sample stores: make_spec's augment seeds, the new config."""
    from garment_ops.dataset.config import from_dict
    from garment_ops.dataset.samples import sketch_to_uint8
    from garment_ops.dataset.specs import make_spec

    root = S.open_root(url)
    cfg = from_dict(dict(root.attrs["config"]))
    grp = root[t]
    spec = make_spec(cfg, t, i)
    faces = np.asarray(grp.attrs["template_faces"])
    verts = grp["verts"][i]
    scfg = SketchConfig(size=cfg.sketch_size)
    return sketch_to_uint8(np.stack([render_sketch(verts, faces, scfg, augment_seed=a) for a in spec.augment_seeds]))


def garment(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "garment_ops.cli", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=timeout, env=env)


def cli_env(ray_cluster) -> dict:
    return {**os.environ, "RAY_ADDRESS": ray_cluster, "PYTHONPATH": str(REPO)}


# ---------------------------------------------------------------- pure parts


def test_resketching_identity_is_refused_by_every_reader():
    body = sketch_identity(SketchConfig())
    mid = resketching_identity(LEGACY_IDENTITY, body, 1)
    assert is_resketching(mid) and not is_resketching(body) and framing_name(mid) == "in progress"
    assert framing_name(body) == "body" and framing_name(LEGACY_IDENTITY) == "fit"
    attrs = {"sketches": {"count": 3, "size": 224, "identity": mid}}
    assert is_resketching(identity_of_store(attrs))
    for call in (lambda: check_complete(mid, "/x.zarr"), lambda: check_framing(mid, body),
                 lambda: check_framing(body, mid), lambda: sketch_config_of(mid)):
        with pytest.raises(GarmentError, match="being resketched.*garment dataset resketch") as e:
            call()
        assert "\n" not in str(e.value)
    assert same_identity(body, sketch_identity(SketchConfig())) and not same_identity(body, LEGACY_IDENTITY)
    assert not same_identity(mid, body)


def test_a_sample_that_cannot_be_drawn_keeps_everything(legacy_store, tmp_path):
    url = fresh(legacy_store, tmp_path)
    from garment_ops.dataset.resketch import ensure_markers

    root = S.open_root(url, "r+")
    grp = root["skirt"]
    ensure_markers(grp)
    grp["verts"][0] = np.full(grp["verts"].shape[1:], np.nan, np.float32)  # damaged: an ok sample without a drape
    before = snapshot(url)
    old = grp["sketches"][0].copy()
    faces = np.asarray(grp.attrs["template_faces"])
    res = resketch_sample(grp, "skirt", 0, 1, SketchConfig(), faces, int(root.attrs["config"]["seed"]))
    assert res["status"] == "sketch_error" and "non-finite" in res["reason"]
    assert np.array_equal(grp["sketches"][0], old) and int(grp["status"][0]) == S.OK
    assert tuple(grp[MARKER][0]) == (0, 0)
    assert_same(before, snapshot(url))
    # a wrong seed is refused too (the sketches would not be the build's)
    res = resketch_sample(grp, "skirt", 1, 1, SketchConfig(), faces, 12345)
    assert res["status"] == "sketch_error" and "seed" in res["reason"]


# ---------------------------------------------------------------- in place


def test_resketch_redraws_the_sketches_and_leaves_everything_else_bit_identical(ray_cluster, legacy_store, tmp_path):
    from garment_ops.learn.data import index_store
    from workflows.resketch import run_resketch

    url = fresh(legacy_store, tmp_path)
    before = snapshot(url)
    old_sketches = {t: S.open_root(url)[t]["sketches"][:] for t in ("skirt", "kimono")}
    report = run_resketch(url, tty=False)
    assert report.status == "finished" and not report.errors
    assert_same(before, snapshot(url))
    root = S.open_root(url)
    target = sketch_identity(SketchConfig(size=224))
    for t in ("skirt", "kimono"):
        grp = root[t]
        status = grp["status"][:]
        ok = np.flatnonzero(status == S.OK)
        assert report.types[t] == {"ok": len(ok), "resketched": len(ok), "done_before": 0, "current": 0,
                                   "sketch_error": 0, "remaining": 0, "framing": "body"}
        assert identity_of_store(dict(grp.attrs)) == json.loads(json.dumps(target))
        passes, counts = read_markers(grp)
        assert (passes[ok] == 1).all() and (counts[ok] == 1).all() and (counts[status != S.OK] == 0).all()
        for i in ok:
            assert np.array_equal(grp["sketches"][i], expected_sketches(url, t, i)), f"{t} {i}"
        # failed samples are left as they were
        bad = status != S.OK
        assert np.array_equal(grp["sketches"][:][bad], old_sketches[t][bad])
    rec = root.attrs["resketches"][-1]
    assert rec["status"] == "finished" and rec["code_version"] == report.code_version
    assert rec["types"]["skirt"]["resketched"] == 9 and rec["identity"]["framing"]["rule"] == "body"
    assert index_store(url, "skirt").n_ok == 9  # learning reads it again
    assert not os.path.exists(url + ".lease")

    again = run_resketch(url, tty=False)  # drawn by today's code: nothing to do
    assert again.status == "finished" and again.resketched == 0
    assert again.types["skirt"]["current"] == 9
    assert (read_markers(S.open_root(url)["skirt"])[1] <= 1).all()


# ---------------------------------------------------------------- --out, the command line


def test_out_copies_then_resketches_the_copy_and_the_source_is_untouched(ray_cluster, legacy_store, tmp_path):
    src = fresh(legacy_store, tmp_path)
    hashes = file_hashes(src)
    out = str(tmp_path / "copy" / "body.zarr")
    r = garment("dataset", "resketch", src, "--out", out, "--workers", "2", "--json", env=cli_env(ray_cluster))
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads(r.stdout)
    assert summary["status"] == "finished" and summary["copy"] == "copied" and summary["source"] == src
    assert summary["types"]["skirt"]["resketched"] == 9 and summary["types"]["kimono"]["resketched"] == 3
    assert summary["seconds"]["wall"] > 0 and summary["seconds"]["cpu"] > 0
    assert summary["identity"]["framing"]["rule"] == "body" and summary["workers"] <= 2
    assert "resketch:" in r.stderr  # the progress line
    assert file_hashes(src) == hashes, "the source store was written"
    assert not os.path.exists(src + ".lease") and not os.path.exists(out + ".lease")
    assert_same(snapshot(src), snapshot(out))  # the copy differs only in its sketches
    grp = S.open_root(out)["kimono"]
    assert np.array_equal(grp["sketches"][0], expected_sketches(out, "kimono", 0))
    info = garment("dataset", "info", out, "--json")
    assert info.returncode == 0 and json.loads(info.stdout)["types"]["skirt"]["sketch_framing"] == "body"
    assert json.loads(garment("dataset", "info", src, "--json").stdout)["types"]["skirt"]["sketch_framing"] == "fit"

    # the same command again finds its finished copy and has nothing left to draw
    r = garment("dataset", "resketch", src, "--out", out, "--json", env=cli_env(ray_cluster))
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout)["copy"] == "resumed" and json.loads(r.stdout)["resketched"] == 0
    # --out onto a foreign folder is refused
    other = tmp_path / "other"
    other.mkdir()
    (other / "x.txt").write_text("mine")
    r = garment("dataset", "resketch", src, "--out", str(other))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "not empty" in r.stderr
    assert (other / "x.txt").read_text() == "mine" and len(list(other.iterdir())) == 1


def _count_done(url: str, t: str) -> int:
    try:
        return int((read_markers(S.open_root(url)[t])[1] > 0).sum())
    except Exception:  # noqa: BLE001 - the marker is being created
        return 0


def test_ctrl_c_stops_cleanly_and_the_rerun_finishes_without_redrawing(ray_cluster, legacy_store, tmp_path):
    from garment_ops.learn.data import index_store
    from workflows.resketch import run_resketch

    url = fresh(legacy_store, tmp_path)
    before = snapshot(url)
    proc = subprocess.Popen([sys.executable, "-m", "garment_ops.cli", "dataset", "resketch", url, "--workers", "1"],
                            cwd=REPO, env=cli_env(ray_cluster), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=ctrl_c_default)
    try:
        t0 = time.monotonic()
        while _count_done(url, "skirt") + _count_done(url, "kimono") < 2:
            assert proc.poll() is None, proc.communicate()[1][-3000:]
            assert time.monotonic() - t0 < 240, "no sample was drawn in 240 s"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err[-3000:]
    assert "interrupted" in err and "run the same command again" in err
    root = S.open_root(url)
    done = {t: read_markers(root[t])[1] for t in ("skirt", "kimono")}
    n_done = sum(int((c > 0).sum()) for c in done.values())
    assert 2 <= n_done < 13, "the interruption left samples to finish"
    assert root.attrs["resketches"][-1]["status"] == "interrupted"
    assert not os.path.exists(url + ".lease")
    # half done: readers refuse it, info says so, a build may not grow it
    half = [t for t in ("skirt", "kimono") if is_resketching(identity_of_store(dict(root[t].attrs)))]
    assert half
    with pytest.raises(GarmentError, match=r"being resketched \(.*\): run garment dataset resketch"):
        index_store(url, half[0])
    with pytest.raises(GarmentError, match="being resketched"):
        S.refuse_if_resketching(root, url)
    info = json.loads(garment("dataset", "info", url, "--json").stdout)
    assert info["types"][half[0]]["sketch_framing"] == "in progress"
    assert any("being resketched" in p for p in info["problems"])

    report = run_resketch(url, tty=False)  # the same again: finishes the rest
    assert report.status == "finished"
    root = S.open_root(url)
    for t in ("skirt", "kimono"):
        grp = root[t]
        ok = grp["status"][:] == S.OK
        passes, counts = read_markers(grp)
        assert (counts[ok] == 1).all(), f"a {t} sample was drawn twice: {counts}"
        assert (passes[ok] == 1).all() and framing_name(identity_of_store(dict(grp.attrs))) == "body"
        # a type the interrupted run finished is current now; the rest were done before this pass
        drawn_before = int((done[t][ok] > 0).sum())
        if report.types[t]["current"]:
            assert report.types[t]["current"] == drawn_before == int(ok.sum())
        else:
            assert report.types[t]["done_before"] == drawn_before
            assert report.types[t]["done_before"] + report.types[t]["resketched"] == int(ok.sum())
        for i in np.flatnonzero(ok):
            assert np.array_equal(grp["sketches"][i], expected_sketches(url, t, i))
    assert_same(before, snapshot(url))


# ---------------------------------------------------------------- refusals


def test_a_second_driver_on_the_store_is_refused_by_the_lease(ray_cluster, legacy_store, tmp_path):
    url = fresh(legacy_store, tmp_path)
    hashes = file_hashes(url)
    lease = L.acquire(url, "garment dataset resketch", settle_s=0.05)
    try:
        r = garment("dataset", "resketch", url, env=cli_env(ray_cluster))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "in use by garment dataset resketch" in r.stderr and f"pid {os.getpid()}" in r.stderr
        cfg = tmp_path / "build.json"  # a build of this store is refused too, before it writes anything
        cfg.write_text(json.dumps({**dict(S.open_root(url).attrs["config"]), "store": url, "mlflow_uri": "off"}))
        r = garment("dataset", "build", "--config", str(cfg), env=cli_env(ray_cluster))
        assert r.returncode == 2 and "in use by garment dataset resketch" in r.stderr, r.stderr[-2000:]
    finally:
        lease.release()
    assert file_hashes(url) == hashes


def test_bad_stores_get_one_clear_line_and_nothing_is_written(legacy_store, tmp_path):
    import zarr

    foreign = tmp_path / "foreign.zarr"
    zarr.open_group(str(foreign), mode="w").attrs["x"] = 1
    plain = tmp_path / "file.zarr"
    plain.write_text("not a store")
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "notes.txt").write_text("x")
    readonly = tmp_path / "ro" / "ds.zarr"
    shutil.copytree(legacy_store, readonly)
    for dirpath, dirs, files in os.walk(readonly.parent, topdown=False):
        for f in files:
            os.chmod(os.path.join(dirpath, f), 0o444)
        os.chmod(dirpath, 0o555)
    cases = {str(tmp_path / "missing.zarr"): "no dataset store", str(foreign): "not a garment dataset store",
             str(plain): "is a file", str(folder): "no dataset store", str(readonly): "read-only"}
    try:
        for store, words in cases.items():
            listing = sorted(os.listdir(tmp_path)) + sorted(os.listdir(readonly.parent))
            hashes = file_hashes(str(readonly))
            r = garment("dataset", "resketch", store)
            assert r.returncode == 2, (store, r.stderr[-2000:])
            assert len(r.stderr.strip().splitlines()) == 1 and words in r.stderr, (store, r.stderr)
            assert sorted(os.listdir(tmp_path)) + sorted(os.listdir(readonly.parent)) == listing, store
            assert file_hashes(str(readonly)) == hashes
    finally:
        for dirpath, dirs, files in os.walk(readonly.parent):
            os.chmod(dirpath, 0o755)
