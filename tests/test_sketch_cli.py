"""``garment sketch`` on the command line, including bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from garment_ops.sketch import load_png
from garment_ops.sketch.shapes import skirt

ROOT = Path(__file__).resolve().parents[1]


def garment(*args):
    return subprocess.run(
        [sys.executable, "-m", "garment_ops.cli", "sketch", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def assert_clean_error(res):
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert "error" in lines[0]


@pytest.fixture(scope="module")
def mesh_path(tmp_path_factory):
    import trimesh

    v, f = skirt(seed=5)
    v = v + np.array([0.0, 0.0, 1.0])  # waist at 1 m: a skirt on the body, inside the body window
    p = tmp_path_factory.mktemp("sketch") / "drape.obj"
    trimesh.Trimesh(v, f, process=False).export(p)
    return p


def test_render_normalize_hog(mesh_path, tmp_path):
    out = tmp_path / "sketch.png"
    res = garment("render", mesh_path, "--out", out, "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["size"] == 224 and summary["strokes"]["suggestive"] > 0
    img = load_png(out)
    assert img.shape == (224, 224) and img.min() < 0.1

    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert garment("render", mesh_path, "--out", a, "--augment", 7, "--size", 160).returncode == 0
    assert garment("render", mesh_path, "--out", b, "--augment", 7, "--size", 160).returncode == 0
    assert np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))
    assert Image.open(a).size == (160, 160)

    big = tmp_path / "drawing.jpg"
    Image.fromarray((img * 255).astype(np.uint8)).resize((700, 700)).convert("RGB").save(big, quality=85)
    norm = tmp_path / "norm.png"
    res = garment("normalize", big, "--out", norm)
    assert res.returncode == 0, res.stderr
    assert "wrote" in res.stdout and load_png(norm).shape == (224, 224)

    res = garment("hog", out, "--json")
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    assert payload["dims"] == 6084 and len(payload["descriptor"]) == 6084
    res = garment("hog", out)
    assert res.returncode == 0 and "6084" in res.stdout


def test_bad_inputs_give_one_clear_line(tmp_path):
    text = tmp_path / "notes.png"
    text.write_text("not an image\n")
    white = tmp_path / "white.png"
    Image.new("RGB", (400, 300), "white").save(white)
    noise = tmp_path / "noise.jpg"
    rng = np.random.default_rng(1)
    Image.fromarray(rng.integers(0, 256, (300, 400, 3), dtype=np.uint8)).save(noise)
    out = tmp_path / "out.png"
    for args in (
        ("normalize", text, "--out", out),
        ("normalize", white, "--out", out),
        ("normalize", noise, "--out", out),
        ("normalize", tmp_path / "missing.png", "--out", out),
        ("hog", text),
        ("render", text, "--out", out),
        ("render", tmp_path / "missing.obj", "--out", out),
        ("render", white, "--out", out, "--size", 3),
    ):
        assert_clean_error(garment(*args))
    assert not out.exists()


def test_non_manifold_mesh_renders_with_one_warning(tmp_path):
    import trimesh

    v, f = skirt(seed=5)
    v = v + np.array([0.0, 0.0, 1.0])
    a, b = f[0, 0], f[0, 1]  # a fin on the first face's edge: three faces share (a, b)
    v = np.vstack([v, v[a] + np.cross(v[b] - v[a], [0.0, 0.0, 1.0])])
    f = np.vstack([f, [[a, b, len(v) - 1]]])
    mesh, out = tmp_path / "fin.obj", tmp_path / "fin.png"
    trimesh.Trimesh(v, f, process=False).export(mesh)
    res = garment("render", mesh, "--out", out, "--json")
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "warning" in lines[0] and "1 non-manifold edge " in lines[0], res.stderr
    assert json.loads(res.stdout)["non_manifold_edges"] == 1 and out.exists()
    assert "wrote" in garment("render", mesh, "--out", out).stdout


def test_a_mesh_outside_the_body_window_is_one_clear_line_and_renders_with_fit(tmp_path):
    import trimesh

    v, f = skirt(seed=5)  # waist at z = 0, hanging below the floor: not in the body's frame
    mesh, out = tmp_path / "low.obj", tmp_path / "low.png"
    trimesh.Trimesh(v, f, process=False).export(mesh)
    res = garment("render", mesh, "--out", out)
    assert_clean_error(res)
    assert "outside the body window" in res.stderr and "--framing fit" in res.stderr and not out.exists()
    res = garment("render", mesh, "--out", out, "--framing", "fit", "--json")
    assert res.returncode == 0 and json.loads(res.stdout)["framing"] == "fit" and out.exists()


def test_manifold_mesh_renders_without_warning(mesh_path, tmp_path):
    res = garment("render", mesh_path, "--out", tmp_path / "s.png", "--json")
    assert res.returncode == 0 and res.stderr == "" and json.loads(res.stdout)["non_manifold_edges"] == 0
