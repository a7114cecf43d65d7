"""Every class of bad input, each with several cases, through the real ``garment``
command line: exit status 2, exactly one line on stderr, no traceback, within a
bounded time and peak memory (the guards that a hang or a 4 GB allocation trips).

The classes follow issue 11: negative and malformed seeds; images too large or
claiming to be; ``--params`` files that are deep, not UTF-8, huge or of the
wrong shape; build configs that are not a mapping, empty, field-less or out of
range (nothing may be created for them); stores that are files, foreign, of
another schema, damaged or not writable; degenerate, huge and out-of-bound
meshes; output to a full device.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from garment_ops import limits as LIM

REPO = Path(__file__).resolve().parents[1]
MAX_SECONDS = 60.0
"""Bounded-time guard per command (the hangs of the issue ran for minutes)."""
MAX_RSS_MB = 1500
"""Peak-memory guard per command (the 1M-vertex OBJ took 4 GB)."""


_LAUNCHER = r"""
import os, signal, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.executable, [sys.executable, "-m", "garment_ops.cli", *sys.argv[2:]])
_, status, ru = os.wait4(pid, 0)
with open(sys.argv[1], "w") as f:
    f.write(str(ru.ru_maxrss))
if os.WIFSIGNALED(status):
    signal.signal(os.WTERMSIG(status), signal.SIG_DFL)
    os.kill(os.getpid(), os.WTERMSIG(status))
sys.exit(os.waitstatus_to_exitcode(status))
"""
"""Runs ``garment`` as a grandchild and writes its peak RSS (KiB) to argv[1].

A direct child's ``ru_maxrss`` is not its own: Linux keeps the high-water mark of
the memory the child had before ``exec``, which for a (v)forked child is the
pytest worker's. After a worker had run a 1.5 GB test, every command here
"peaked" at 1543 MB. Forked from this small launcher, the command's figure is
its own (measured: 10.6 MB for ``python -c pass`` beside a 1.6 GB parent, against
1612 MB as a direct child).
"""


def run_cli(args, cwd, stdout_path=None, env=None):
    """Run ``garment ARGS``; returns (exit code, stdout, stderr, seconds, peak RSS MB)."""
    out = open(stdout_path or os.path.join(cwd, ".stdout"), "wb")
    err_path = os.path.join(cwd, ".stderr")
    rss_path = os.path.join(cwd, ".peak_rss")
    if os.path.exists(rss_path):
        os.remove(rss_path)
    with open(err_path, "wb") as err:
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, "-c", _LAUNCHER, rss_path, *map(str, args)], cwd=cwd, stdout=out,
                             stderr=err, env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})},
                             start_new_session=True)
        while True:
            pid, status, _ = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - t0 > MAX_SECONDS:
                os.killpg(p.pid, signal.SIGKILL)
                os.wait4(p.pid, 0)
                p.returncode = -9
                pytest.fail(f"garment {' '.join(map(str, args))} hung (> {MAX_SECONDS} s)")
            time.sleep(0.02)
        p.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.monotonic() - t0
    out.close()
    stdout = "" if out.name == "/dev/full" else Path(out.name).read_text(errors="replace")
    rss_mb = int(Path(rss_path).read_text()) / 1024
    return p.returncode, stdout, Path(err_path).read_text(errors="replace"), seconds, rss_mb


def assert_one_line_error(args, cwd, fragment=None, **kw):
    code, out, err, seconds, rss = run_cli(args, cwd, **kw)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err[-3000:]
    assert code == 2, (code, err[-2000:], out[-500:])
    assert len(lines) == 1, err[-3000:]
    assert len(lines[0]) <= LIM.MAX_MESSAGE_CHARS + 80, lines[0][:300]
    assert "error" in lines[0]
    if fragment:
        assert fragment.lower() in lines[0].lower(), lines[0]
    assert seconds < MAX_SECONDS and rss < MAX_RSS_MB, (seconds, rss)
    return lines[0]


# ---------------------------------------------------------------- files the cases use


def _png_header(w: int, h: int) -> bytes:
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))


def _obj(path: Path, v, f) -> None:
    with open(path, "w") as fh:
        for p in v:
            fh.write("v %r %r %r\n" % tuple(float(x) for x in p))
        for t in f:
            fh.write("f %d %d %d\n" % tuple(int(i) + 1 for i in t))


def _fake_store(path: Path, n_ok: int = 4, n: int = 6) -> None:
    """A small real store (schema, arrays, attributes) with ``n_ok`` ok samples written by hand."""
    from garment_ops.dataset import config as C
    from garment_ops.dataset import store as S
    from garment_ops.dataset.samples import SampleRecord, bump_sim_count, write_sample

    cfg = C.from_dict({"garment_types": ["skirt"], "samples_per_type": n, "resolution": "coarse",
                       "sketches_per_drape": 2, "sketch_size": 64, "store": str(path)})
    S.prepare(cfg, cfg.store, "v-test")
    grp = S.open_root(cfg.store, "r+")["skirt"]
    v = grp.attrs["n_vertices"]
    rng = np.random.default_rng(0)
    for i in range(n_ok):
        write_sample(grp, i, SampleRecord(
            S.OK, "", 100 + i, params=np.full(11, 0.5), material=np.array([500.0, 1e-5, 50.0]), betas=np.zeros(10),
            verts=rng.random((v, 3)), uv=rng.random((v, 2)), sketches=rng.random((2, 64, 64)), stats={}))
        bump_sim_count(grp, i)


@pytest.fixture(scope="module")
def d(tmp_path_factory):
    """A folder with every bad file; returns its path."""
    d = tmp_path_factory.mktemp("bad")
    # images
    (d / "claim100k.png").write_bytes(_png_header(100_000, 100_000))
    (d / "claim9k.png").write_bytes(_png_header(9_000, 9_000))
    (d / "claim60k.png").write_bytes(_png_header(60_000, 60_000))
    (d / "wide.png").write_bytes(_png_header(LIM.MAX_IMAGE_PIXELS, 2))
    from PIL import Image

    Image.new("L", (8000, 8000), 255).save(d / "real8k.png")
    Image.new("L", (5000, 100), 255).save(d / "side5k.png")
    with open(d / "huge_bytes.png", "wb") as fh:
        fh.write(_png_header(100, 100))
        fh.truncate(LIM.MAX_IMAGE_BYTES + 1)
    (d / "text.png").write_text("not an image\n")
    (d / "empty.png").write_bytes(b"")
    Image.new("L", (300, 300), 0).save(d / "ok.png")
    (d / "truncated.png").write_bytes((d / "ok.png").read_bytes()[:60])
    (d / "adir.png").mkdir()
    # --params
    (d / "deep_list.json").write_text("[" * 100_000 + "]" * 100_000)
    (d / "deep_dict.json").write_text('{"a":' * 50_000 + "1" + "}" * 50_000)
    (d / "latin1.json").write_bytes(b'{"length": 0.5, "l\xe9ngth": 1}')
    (d / "keys300k.json").write_text(json.dumps({f"k{i}": 1 for i in range(300_000)}))
    (d / "list.json").write_text("[1, 2]")
    (d / "number.json").write_text("5")
    (d / "null.json").write_text("null")
    (d / "nan.json").write_text('{"length": NaN}')
    (d / "longname.json").write_text(json.dumps({"x" * 1_000_000: 1}))
    (d / "longvalue.json").write_text(json.dumps({"length": "y" * 1_000_000}))
    (d / "params_not_dict.json").write_text(json.dumps({"parameters": 5}))
    (d / "wrong_type.json").write_text(json.dumps({"garment_type": "z" * 10_000, "parameters": {}}))
    (d / "material_list.json").write_text(json.dumps({"parameters": {}, "material": [1, 2]}))
    with open(d / "big.json", "wb") as fh:
        fh.write(b"{}")
        fh.truncate(LIM.MAX_JSON_BYTES + 10)
    # build configs (each names a store that must not be created)
    ok = {"garment_types": ["skirt"], "samples_per_type": 2, "resolution": "coarse", "store": str(d / "never.zarr"),
          "mlflow_uri": "off"}

    def cfg(name, text=None, **fields):
        (d / name).write_text(text if text is not None else json.dumps({**ok, **fields}))

    cfg("list.yaml", "- a\n- b\n")
    cfg("string.yaml", "just a string\n")
    cfg("empty.yaml", "")
    cfg("comments.yaml", "# nothing here\n")
    cfg("empty.json", "{}")
    cfg("fieldless.yaml", "name: lonely\n")
    cfg("nostore.yaml", "samples_per_type: 2\n")
    cfg("huge_count.json", samples_per_type=100_000_000_000_000)
    cfg("zero_count.json", samples_per_type=0)
    cfg("str_count.json", samples_per_type="many")
    cfg("float_count.json", samples_per_type=2.5)
    cfg("substeps_four.json", drape={"substeps": "four"})
    cfg("substeps_zero.json", drape={"substeps": 0})
    cfg("fps_neg.json", drape={"fps": -60})
    cfg("selfcol_str.json", drape={"self_collision": "yes"})
    cfg("drape_unknown.json", drape={"substepz": 4})
    cfg("min_gt_max.json", drape={"min_frames": 500, "max_frames": 20})
    cfg("drape_list.json", drape=[1, 2])
    cfg("device_gpu.json", device="gpu")
    cfg("drape_device.json", drape={"device": "cuda"})
    cfg("gpus_zero.json", device="auto", gpus_per_task=0)
    cfg("tf_str.json", test_fraction="abc")
    cfg("types_int.json", garment_types=5)
    cfg("types_dress.json", garment_types=["dress"])
    cfg("seed_neg.json", seed=-1)
    cfg("workers_zero.json", workers=0)
    cfg("budget_str.json", time_budget_s="fast")
    cfg("unknown_many.json", **{f"field{i}": 1 for i in range(5000)})
    cfg("budget_inf.yaml", f"samples_per_type: 2\nstore: {d / 'never.zarr'}\ntime_budget_s: .inf\n")
    cfg("nan_interval.yaml", f"samples_per_type: 2\nstore: {d / 'never.zarr'}\nprogress_interval_s: .nan\n")
    cfg("alias.yaml", "a: &x [1, 2]\nb: *x\n")
    cfg("deep.yaml", "a: " + "[" * 5000 + "]" * 5000 + "\n")
    cfg("bad_syntax.yaml", "a: [1, 2\n")
    (d / "binary.yaml").write_bytes(b"\xff\xfe\x00garbage")
    cfg("intkey.yaml", f"samples_per_type: 2\nstore: {d / 'never.zarr'}\n1: 2\n")
    # stores
    (d / "regular_file.zarr").write_text("I am a file\n")
    (d / "foreign_dir").mkdir()
    (d / "foreign_dir" / "notes.txt").write_text("my files\n")
    import zarr

    zarr.open_group(str(d / "foreign.zarr"), mode="w", zarr_format=3).create_array("x", shape=(3,), dtype="f4")
    _fake_store(d / "good.zarr")
    for name in ("v99.zarr", "truncated_root.zarr", "corrupt_verts.zarr", "deleted_verts.zarr", "corrupt_status.zarr",
                 "truncated_sketch.zarr", "corrupt_params.zarr"):
        shutil.copytree(d / "good.zarr", d / name)
    zj = d / "v99.zarr" / "zarr.json"
    meta = json.loads(zj.read_text())
    meta["attributes"]["schema_version"] = 99
    zj.write_text(json.dumps(meta))
    zj = d / "truncated_root.zarr" / "zarr.json"
    zj.write_bytes(zj.read_bytes()[: len(zj.read_bytes()) // 2])
    (d / "corrupt_verts.zarr/skirt/verts/c/1/0/0").write_bytes(os.urandom(40))
    (d / "deleted_verts.zarr/skirt/verts/c/2/0/0").unlink()
    (d / "corrupt_status.zarr/skirt/status/c/1").write_bytes(b"\x00\x01")
    sk = d / "truncated_sketch.zarr/skirt/sketches/c/3/0/0/0"
    sk.write_bytes(sk.read_bytes()[:7])
    (d / "corrupt_params.zarr/skirt/params/c/0/0").write_bytes(b"garbage!")
    for name, store in (("store_file.json", "regular_file.zarr"), ("store_foreign_dir.json", "foreign_dir"),
                        ("store_foreign.json", "foreign.zarr"), ("store_v99.json", "v99.zarr"),
                        ("store_trunc.json", "truncated_root.zarr"), ("store_status.json", "corrupt_status.zarr")):
        cfg(name, store=str(d / store), sketches_per_drape=2, sketch_size=64)
    # meshes
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1.0]])
    _obj(d / "zero.obj", np.zeros((3, 3)), [[0, 1, 2]])
    _obj(d / "collinear.obj", [[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])
    _obj(d / "plus1e38.obj", tri * 1e38, [[0, 1, 2]])
    _obj(d / "minus1e38.obj", -tri * 1e38, [[0, 1, 2]])
    _obj(d / "far.obj", tri + 1e7, [[0, 1, 2]])
    _obj(d / "dup_index.obj", tri, [[0, 0, 1]])
    (d / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n")
    (d / "bad_index.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 9\n")
    (d / "text.obj").write_text("hello world\n")
    (d / "empty.obj").write_text("")
    (d / "garbage.stl").write_bytes(os.urandom(300))
    with open(d / "million.obj", "w") as fh:  # 1M vertices, 2M faces: refused before it is parsed
        fh.write("v 0 0 0\nv 1 0 0\nv 0 0 1\n" * 333_334)
        fh.write("f 1 2 3\n" * 2_000_000)
    with open(d / "huge_bytes.obj", "wb") as fh:
        fh.truncate(LIM.MAX_MESH_BYTES + 1)
    _obj(d / "ok.obj", tri, [[0, 1, 2]])
    return d


O = "--out"
CASES = [
    # --- seeds: negative, too large, not integers, everywhere a seed is taken
    ("seed body -5", ["body", "--seed", "-5", O, "{d}/b.obj"], "seed"),
    ("seed body 2^64", ["body", "--seed", str(2**64), O, "{d}/b.obj"], "seed"),
    ("seed body text", ["body", "--seed", "abc", O, "{d}/b.obj"], "seed"),
    ("seed body float", ["body", "--seed", "1.5", O, "{d}/b.obj"], "seed"),
    ("seed pattern -1", ["pattern", "skirt", "--seed", "-1", O, "{d}/p"], "seed"),
    ("seed pattern body -3", ["pattern", "skirt", "--body-seed", "-3", O, "{d}/p"], "seed"),
    ("seed drape -2", ["drape", "skirt", "--seed", "-2", O, "{d}/dr"], "seed"),
    ("seed drape body -7", ["drape", "kimono", "--body-seed", "-7", O, "{d}/dr"], "seed"),
    ("seed augment -1", ["sketch", "render", "{d}/ok.obj", O, "{d}/s.png", "--augment", "-1"], "seed"),
    ("seed augment huge", ["sketch", "render", "{d}/ok.obj", O, "{d}/s.png", "--augment", "1" + "0" * 40], "seed"),
    ("seed demo -1", ["demo", "--seed", "-1", O, "{d}/demo"], "seed"),
    ("seed demo 1e3", ["demo", "--seed", "1e3", O, "{d}/demo"], "seed"),
    # --- images: claimed or real pixel counts beyond the cap, bytes beyond the cap, not images
    ("image normalize claims 100000^2", ["sketch", "normalize", "{d}/claim100k.png", O, "{d}/n.png"], "megapixels"),
    ("image hog claims 100000^2", ["sketch", "hog", "{d}/claim100k.png"], "megapixels"),
    ("image normalize claims 60000^2", ["sketch", "normalize", "{d}/claim60k.png", O, "{d}/n.png"], "megapixels"),
    ("image normalize claims 9000^2", ["sketch", "normalize", "{d}/claim9k.png", O, "{d}/n.png"], "megapixels"),
    ("image normalize wide", ["sketch", "normalize", "{d}/wide.png", O, "{d}/n.png"], "megapixels"),
    ("image normalize real 8000^2", ["sketch", "normalize", "{d}/real8k.png", O, "{d}/n.png"], "megapixels"),
    ("image hog real 8000^2", ["sketch", "hog", "{d}/real8k.png"], "megapixels"),
    ("image hog side 5000", ["sketch", "hog", "{d}/side5k.png"], "a side"),
    ("image bytes", ["sketch", "normalize", "{d}/huge_bytes.png", O, "{d}/n.png"], "MiB"),
    ("image text", ["sketch", "normalize", "{d}/text.png", O, "{d}/n.png"], "not a readable image"),
    ("image empty", ["sketch", "hog", "{d}/empty.png"], "not a readable image"),
    ("image truncated", ["sketch", "normalize", "{d}/truncated.png", O, "{d}/n.png"], "not a readable image"),
    ("image directory", ["sketch", "normalize", "{d}/adir.png", O, "{d}/n.png"], "directory"),
    ("image missing", ["sketch", "hog", "{d}/nope.png"], "no such file"),
    # --- --params: deep, not UTF-8, huge, long echoes, wrong shapes
    ("params deep list", ["pattern", "skirt", "--params", "{d}/deep_list.json", O, "{d}/p"], "nested"),
    ("params deep dict", ["pattern", "skirt", "--params", "{d}/deep_dict.json", O, "{d}/p"], "nested"),
    ("params latin-1", ["pattern", "skirt", "--params", "{d}/latin1.json", O, "{d}/p"], "UTF-8"),
    ("params 300k keys", ["pattern", "skirt", "--params", "{d}/keys300k.json", O, "{d}/p"], "more"),
    ("params list", ["pattern", "skirt", "--params", "{d}/list.json", O, "{d}/p"], "JSON object"),
    ("params number", ["pattern", "shirt", "--params", "{d}/number.json", O, "{d}/p"], "JSON object"),
    ("params null", ["pattern", "kimono", "--params", "{d}/null.json", O, "{d}/p"], "JSON object"),
    ("params NaN", ["pattern", "skirt", "--params", "{d}/nan.json", O, "{d}/p"], "finite"),
    ("params 1 MB name", ["pattern", "skirt", "--params", "{d}/longname.json", O, "{d}/p"], "unknown"),
    ("params 1 MB value", ["pattern", "skirt", "--params", "{d}/longvalue.json", O, "{d}/p"], "number"),
    ("params parameters not a dict", ["pattern", "skirt", "--params", "{d}/params_not_dict.json", O, "{d}/p"], "object"),
    ("params long garment_type", ["pattern", "skirt", "--params", "{d}/wrong_type.json", O, "{d}/p"], "not a skirt"),
    ("params material list", ["drape", "skirt", "--params", "{d}/material_list.json", O, "{d}/p"], "material"),
    ("params too big", ["pattern", "skirt", "--params", "{d}/big.json", O, "{d}/p"], "MiB"),
    ("params directory", ["pattern", "skirt", "--params", "{d}", O, "{d}/p"], "directory"),
    # --- build configs: not a mapping, empty, field-less, out of range; bad drape overrides
    ("config list", ["dataset", "build", "--config", "{d}/list.yaml"], "mapping"),
    ("config string", ["dataset", "build", "--config", "{d}/string.yaml"], "mapping"),
    ("config empty", ["dataset", "build", "--config", "{d}/empty.yaml"], "required"),
    ("config comments only", ["dataset", "build", "--config", "{d}/comments.yaml"], "required"),
    ("config {}", ["dataset", "build", "--config", "{d}/empty.json"], "required"),
    ("config field-less", ["dataset", "build", "--config", "{d}/fieldless.yaml"], "samples_per_type"),
    ("config no store", ["dataset", "build", "--config", "{d}/nostore.yaml"], "store"),
    ("config 1e14 samples", ["dataset", "build", "--config", "{d}/huge_count.json"], "samples_per_type"),
    ("config --samples-per-type 1e12", ["dataset", "build", "--config", "{d}/zero_count.json", "--samples-per-type",
                                        str(10**12)], "samples_per_type"),
    ("config 0 samples", ["dataset", "build", "--config", "{d}/zero_count.json"], "samples_per_type"),
    ("config samples text", ["dataset", "build", "--config", "{d}/str_count.json"], "samples_per_type"),
    ("config samples 2.5", ["dataset", "build", "--config", "{d}/float_count.json"], "samples_per_type"),
    ("config substeps four", ["dataset", "build", "--config", "{d}/substeps_four.json"], "substeps"),
    ("config substeps 0", ["dataset", "build", "--config", "{d}/substeps_zero.json"], "substeps"),
    ("config fps -60", ["dataset", "build", "--config", "{d}/fps_neg.json"], "fps"),
    ("config self_collision yes", ["dataset", "build", "--config", "{d}/selfcol_str.json"], "self_collision"),
    ("config drape typo", ["dataset", "build", "--config", "{d}/drape_unknown.json"], "substepz"),
    ("config min > max frames", ["dataset", "build", "--config", "{d}/min_gt_max.json"], "min_frames"),
    ("config drape list", ["dataset", "build", "--config", "{d}/drape_list.json"], "drape"),
    ("config device gpu", ["dataset", "build", "--config", "{d}/device_gpu.json"], "device must be one of cpu, cuda, auto"),
    ("config drape.device", ["dataset", "build", "--config", "{d}/drape_device.json"], "drape.device"),
    ("config gpus_per_task 0", ["dataset", "build", "--config", "{d}/gpus_zero.json"], "gpus_per_task"),
    ("config test_fraction text", ["dataset", "build", "--config", "{d}/tf_str.json"], "test_fraction"),
    ("config garment_types 5", ["dataset", "build", "--config", "{d}/types_int.json"], "garment_types"),
    ("config garment_types dress", ["dataset", "build", "--config", "{d}/types_dress.json"], "garment_types"),
    ("config seed -1", ["dataset", "build", "--config", "{d}/seed_neg.json"], "seed"),
    ("config workers 0", ["dataset", "build", "--config", "{d}/workers_zero.json"], "workers"),
    ("config budget text", ["dataset", "build", "--config", "{d}/budget_str.json"], "time_budget_s"),
    ("config budget inf", ["dataset", "build", "--config", "{d}/budget_inf.yaml"], "time_budget_s"),
    ("config interval nan", ["dataset", "build", "--config", "{d}/nan_interval.yaml"], "progress_interval_s"),
    ("config 5000 unknown fields", ["dataset", "build", "--config", "{d}/unknown_many.json"], "more"),
    ("config YAML alias", ["dataset", "build", "--config", "{d}/alias.yaml"], "alias"),
    ("config deep YAML", ["dataset", "build", "--config", "{d}/deep.yaml"], "nested"),
    ("config bad YAML", ["dataset", "build", "--config", "{d}/bad_syntax.yaml"], "YAML"),
    ("config binary", ["dataset", "build", "--config", "{d}/binary.yaml"], "UTF-8"),
    ("config int key", ["dataset", "build", "--config", "{d}/intkey.yaml"], "unknown"),
    ("config missing", ["dataset", "build", "--config", "{d}/nope.yaml"], "no such file"),
    ("config --workers -1", ["dataset", "build", "--config", "{d}/zero_count.json", "--samples-per-type", "2",
                             "--workers", "-1"], "workers"),
    # --- stores named by a build: a file, foreign, another schema, damaged
    ("build store is a file", ["dataset", "build", "--config", "{d}/store_file.json"], "is a file"),
    ("build store foreign dir", ["dataset", "build", "--config", "{d}/store_foreign_dir.json"], "not a dataset store"),
    ("build store foreign zarr", ["dataset", "build", "--config", "{d}/store_foreign.json"], "not a garment dataset"),
    ("build store v99", ["dataset", "build", "--config", "{d}/store_v99.json"], "schema_version 99"),
    ("build store truncated root", ["dataset", "build", "--config", "{d}/store_trunc.json"], "damaged"),
    ("build store corrupt status", ["dataset", "build", "--config", "{d}/store_status.json"], "damaged"),
    # --- stores read by info / show / verify
    ("info regular file", ["dataset", "info", "{d}/regular_file.zarr"], "is a file"),
    ("info missing", ["dataset", "info", "{d}/nope.zarr"], "no dataset store"),
    ("info foreign dir", ["dataset", "info", "{d}/foreign_dir"], "no dataset store"),
    ("info foreign zarr", ["dataset", "info", "{d}/foreign.zarr"], "not a garment dataset"),
    ("info v99", ["dataset", "info", "{d}/v99.zarr"], "schema_version 99"),
    ("info truncated root", ["dataset", "info", "{d}/truncated_root.zarr"], "zarr.json"),
    ("show truncated root", ["dataset", "show", "{d}/truncated_root.zarr", "skirt", "0", O, "{d}/sh"], "zarr.json"),
    ("show v99", ["dataset", "show", "{d}/v99.zarr", "skirt", "0", O, "{d}/sh"], "schema_version"),
    ("show corrupt verts", ["dataset", "show", "{d}/corrupt_verts.zarr", "skirt", "1", O, "{d}/sh"], "'verts'"),
    ("show deleted verts", ["dataset", "show", "{d}/deleted_verts.zarr", "skirt", "2", O, "{d}/sh"], "'verts'"),
    ("show corrupt status", ["dataset", "show", "{d}/corrupt_status.zarr", "skirt", "1", O, "{d}/sh"], "'status'"),
    ("show truncated sketch", ["dataset", "show", "{d}/truncated_sketch.zarr", "skirt", "3", O, "{d}/sh"], "sketches"),
    ("show corrupt params", ["dataset", "show", "{d}/corrupt_params.zarr", "skirt", "0", O, "{d}/sh"], "'params'"),
    ("show index -1", ["dataset", "show", "{d}/good.zarr", "skirt", "-1", O, "{d}/sh"], "out of range"),
    ("show index 10^30", ["dataset", "show", "{d}/good.zarr", "skirt", "1" + "0" * 30, O, "{d}/sh"], "out of range"),
    ("show missing group", ["dataset", "show", "{d}/good.zarr", "kimono", "0", O, "{d}/sh"], "no 'kimono' group"),
    ("verify regular file", ["dataset", "verify", "{d}/regular_file.zarr"], "is a file"),
    ("verify foreign", ["dataset", "verify", "{d}/foreign.zarr", "--repair"], "not a garment dataset"),
    ("verify v99", ["dataset", "verify", "{d}/v99.zarr"], "schema_version 99"),
    ("verify truncated root", ["dataset", "verify", "{d}/truncated_root.zarr", "--repair"], "damaged"),
    # --- meshes: degenerate, out of bounds, too large, not meshes
    ("mesh all zero", ["sketch", "render", "{d}/zero.obj", O, "{d}/s.png"], "degenerate"),
    ("mesh collinear", ["sketch", "render", "{d}/collinear.obj", O, "{d}/s.png"], "degenerate"),
    ("mesh +1e38", ["sketch", "render", "{d}/plus1e38.obj", O, "{d}/s.png"], "beyond"),
    ("mesh -1e38", ["sketch", "render", "{d}/minus1e38.obj", O, "{d}/s.png"], "beyond"),
    ("mesh 1e7 away", ["sketch", "render", "{d}/far.obj", O, "{d}/s.png"], "beyond"),
    ("mesh repeated index", ["sketch", "render", "{d}/dup_index.obj", O, "{d}/s.png"], "no triangles"),
    ("mesh NaN", ["sketch", "render", "{d}/nan.obj", O, "{d}/s.png"], "NaN"),
    ("mesh bad index", ["sketch", "render", "{d}/bad_index.obj", O, "{d}/s.png"], "mesh"),
    ("mesh text", ["sketch", "render", "{d}/text.obj", O, "{d}/s.png"], "triangles"),
    ("mesh empty", ["sketch", "render", "{d}/empty.obj", O, "{d}/s.png"], "triangles"),
    ("mesh garbage stl", ["sketch", "render", "{d}/garbage.stl", O, "{d}/s.png"], "triangle"),
    ("mesh 1M vertices", ["sketch", "render", "{d}/million.obj", O, "{d}/s.png"], "accepted"),
    ("mesh bytes", ["sketch", "render", "{d}/huge_bytes.obj", O, "{d}/s.png"], "MiB"),
    ("mesh missing", ["sketch", "render", "{d}/nope.obj", O, "{d}/s.png"], "no such"),
    ("mesh size 0", ["sketch", "render", "{d}/ok.obj", O, "{d}/s.png", "--size", "0"], "size"),
    ("mesh size 10^6", ["sketch", "render", "{d}/ok.obj", O, "{d}/s.png", "--size", "1000000"], "size"),
    ("mesh line width nan", ["sketch", "render", "{d}/ok.obj", O, "{d}/s.png", "--line-width", "nan"], "line width"),
    # --- other numbers and outputs
    ("drape budget nan", ["drape", "skirt", "--budget", "nan", O, "{d}/dr"], "budget"),
    ("drape budget -1", ["drape", "skirt", "--budget", "-1", O, "{d}/dr"], "budget"),
    ("drape budget inf", ["drape", "skirt", "--budget", "inf", O, "{d}/dr"], "budget"),
    ("drape device gpu", ["drape", "skirt", "--device", "gpu", O, "{d}/dr"], "--device must be one of"),
    ("betas inf", ["body", "--betas=1e400,0,0,0,0,0,0,0,0,0", O, "{d}/b.obj"], "betas"),
    ("material nan", ["pattern", "skirt", "--material", "stretch=nan", O, "{d}/p"], "stretch"),
    ("material 10^6 items", ["pattern", "skirt", "--material", "x=1," * 3 + "y", O, "{d}/p"], "material"),
    ("out into a file", ["pattern", "skirt", O, "{d}/ok.obj/sub"], "{d}/ok.obj"),
    ("out to /dev/full (body)", ["body", O, "/dev/full"], "No space left"),
    ("out to /dev/full (sketch)", ["sketch", "render", "{d}/ok.obj", O, "/dev/full"], "No space left"),
]


@pytest.mark.parametrize("name, args, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_clear_line(d, name, args, fragment):
    args = [str(a).replace("{d}", str(d)) for a in args]
    assert_one_line_error(args, str(d), fragment.replace("{d}", str(d)) if fragment else None)
    if "build" in args:
        assert not (d / "never.zarr").exists(), "a refused config created its store"


@pytest.mark.parametrize("args", [["params", "shirt", "--json"], ["params", "material"],
                                  ["sketch", "hog", "{d}/ok.png", "--json"]])
def test_stdout_on_a_full_device_is_one_clear_line(d, args):
    args = [a.replace("{d}", str(d)) for a in args]
    assert_one_line_error(args, str(d), "No space left", stdout_path="/dev/full")


def test_capped_echo_of_300k_unknown_keys(d):
    line = assert_one_line_error(["pattern", "skirt", "--params", str(d / "keys300k.json"), O, str(d / "p")], str(d))
    assert "and 299992 more" in line and len(line) < 1000


def test_info_counts_unreadable_samples_and_warns(d):
    code, out, err, _, _ = run_cli(["dataset", "info", str(d / "corrupt_status.zarr"), "--json"], str(d))
    assert code == 0, err
    s = json.loads(out)
    assert s["types"]["skirt"]["unreadable"] == 1 and s["totals"]["unreadable"] == 1
    assert s["types"]["skirt"]["ok"] == 3  # the other three ok samples still count
    assert any("unreadable" in p for p in s["problems"])


def test_info_warns_about_a_missing_group(d, tmp_path):
    store = tmp_path / "nogroup.zarr"
    shutil.copytree(d / "good.zarr", store)
    zj = store / "zarr.json"
    meta = json.loads(zj.read_text())
    meta["attributes"]["identity"]["garment_types"] = ["skirt", "kimono"]
    zj.write_text(json.dumps(meta))
    code, out, err, _, _ = run_cli(["dataset", "info", str(store)], str(tmp_path))
    assert code == 0, err
    assert "warning: the store lists kimono but has no kimono group" in out


def test_info_warns_about_a_group_only_its_config_lists(d, tmp_path):
    store = tmp_path / "configonly.zarr"
    shutil.copytree(d / "good.zarr", store)
    zj = store / "zarr.json"
    meta = json.loads(zj.read_text())
    meta["attributes"]["config"]["garment_types"] = ["skirt", "shirt", "kimono"]
    zj.write_text(json.dumps(meta))
    code, out, err, _, _ = run_cli(["dataset", "info", str(store)], str(tmp_path))
    assert code == 0, err
    missing = [ln for ln in out.splitlines() if ln.startswith("warning:") and ln.endswith("group")]
    assert missing == ["warning: the store's config lists shirt but has no shirt group",
                       "warning: the store's config lists kimono but has no kimono group"], out
    code, out, err, _, _ = run_cli(["dataset", "info", str(store), "--json"], str(tmp_path))
    assert code == 0, err
    assert json.loads(out)["problems"][:2] == [w.removeprefix("warning: ") for w in missing]


def test_the_prebuilt_store_is_still_read(tmp_path):
    shared = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "train-v1.zarr"  # ../shared beside the repo
    if not shared.exists():
        pytest.skip("no prebuilt store in ../shared/datasets")
    code, out, err, _, _ = run_cli(["dataset", "info", str(shared), "--json"], str(tmp_path))
    assert code == 0, err
    s = json.loads(out)
    assert s["totals"]["samples"] > 0 and s["totals"]["unreadable"] == 0 and not s["problems"]


def test_the_caps_are_not_refusals_of_ordinary_input(d):
    """The limits leave real inputs alone: a 300 px drawing and a small mesh go through."""
    code, _, err, _, _ = run_cli(["sketch", "render", str(d / "ok.obj"), O, str(d / "ok_out.png")], str(d))
    assert code == 0, err
    code, _, err, _, _ = run_cli(["sketch", "hog", str(d / "ok.png")], str(d))
    assert code == 0, err
