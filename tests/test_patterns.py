"""Sewing patterns: sewability, one topology per type, ease on real bodies, UVs, exports.

Table-driven over garment type x body x parameter set (defaults, every
parameter at each end of its range, random corners of the parameter box and
uniform random samples).
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from garment_ops.body import BETA_BOUND, NUM_BETAS, girth_at, make_body, measure, sample_betas
from garment_ops.errors import GarmentError, ParameterError
from garment_ops.patterns import (
    GARMENTS,
    MIN_EASE,
    Material,
    from_dict,
    make_sample,
    random_sample,
    specs,
    template,
)
from garment_ops.patterns import export
from garment_ops.patterns.core import is_simple, polyline_length
from garment_ops.patterns.template import triangle_quality

REPO = Path(__file__).resolve().parents[1]
TYPES = tuple(GARMENTS)


@lru_cache(maxsize=None)
def body(key: str):
    """Bodies used across the tests: the mean, sampled ones and box corners."""
    if key == "mean":
        return make_body(None)
    kind, n = key.split(":")
    if kind == "seed":
        return make_body(sample_betas(np.random.default_rng(int(n))))
    # deterministic corners of the box |B_i| <= BETA_BOUND
    signs = np.where(np.random.default_rng(1000 + int(n)).random(NUM_BETAS) < 0.5, -1.0, 1.0)
    return make_body(signs * BETA_BOUND)


BODIES = ("mean", "seed:1", "seed:2", "seed:3", "corner:0", "corner:1", "corner:2", "corner:3")


def parameter_sets(gtype: str, n_random: int = 12, n_corners: int = 12):
    """(label, params dict) covering defaults, extremes, corners and random draws."""
    cls = GARMENTS[gtype].params_cls
    sp = specs(cls)
    default = {s.name: s.default for s in sp}
    out = [("default", default)]
    for s in sp:
        out.append((f"{s.name}=low", {**default, s.name: s.low}))
        out.append((f"{s.name}=high", {**default, s.name: s.high}))
    rng = np.random.default_rng(7)
    for k in range(n_corners):
        out.append((f"corner{k}", {s.name: (s.high if rng.random() < 0.5 else s.low) for s in sp}))
    for k in range(n_random):
        out.append((f"random{k}", {s.name: s.low + rng.random() * (s.high - s.low) for s in sp}))
    return out


def test_paper_parameter_counts():
    counts = {t: len(specs(g.params_cls)) for t, g in GARMENTS.items()}
    assert counts == {"shirt": 9, "skirt": 11, "kimono": 4}
    assert [s.name for s in specs(Material)] == ["stretch", "bend", "shear"]
    for cls in [g.params_cls for g in GARMENTS.values()] + [Material]:
        for s in specs(cls):
            assert s.low < s.high and s.low <= s.default <= s.high
            assert s.unit and s.doc


@pytest.mark.parametrize("gtype", TYPES)
@pytest.mark.parametrize("bkey", BODIES)
def test_every_sample_is_sewable(gtype, bkey):
    """Simple positive panels, stitch lengths in their declared ratio, no folded triangle."""
    m = measure(body(bkey))
    tpl = template(gtype, "coarse")
    for label, values in parameter_sets(gtype):
        s = make_sample(gtype, values, m, resolution="coarse")
        for panel in s.pattern.panels:
            assert panel.area > 0, (label, panel.name)
            assert is_simple(panel.outline()), (label, panel.name)
        for st, chains in zip(s.pattern.stitches, s.stitches):
            la, lb = s.pattern.stitch_length(st.a), s.pattern.stitch_length(st.b)
            assert abs(la - st.gather * lb) <= 0.005 * st.gather * lb, (label, st.name, la, lb)
            # the meshed chains keep the ratio up to the chord error of coarse curved
            # edges (boundary vertices sit at equal arc length on each side)
            ca = polyline_length(s.mesh.rest_cm[chains.a])
            cb = polyline_length(s.mesh.rest_cm[chains.b])
            assert abs(ca - st.gather * cb) <= 0.025 * st.gather * cb, (label, st.name, ca, cb)
            assert len(chains.a) == len(chains.b) >= 3
        area, angle = triangle_quality(s.mesh.rest_cm, s.mesh.faces)
        assert area.min() > 0.0, (label, "inverted triangle")
        assert angle.min() > 2.0, (label, angle.min())  # not degenerate (worst seen ~4.8 deg at corners)
        assert np.array_equal(s.mesh.faces, tpl.faces)


@pytest.mark.parametrize("gtype", TYPES)
def test_reference_triangulation_quality(gtype):
    for res, (lo, hi) in {"coarse": (500, 1000), "default": (2500, 5000)}.items():
        s = make_sample(gtype, None, None, resolution=res)
        n = s.mesh.rest_cm.shape[0]
        assert lo <= n <= hi, (res, n)
        _, angle = triangle_quality(s.mesh.rest_cm, s.mesh.faces)
        assert angle.min() >= 20.0, (res, angle.min())


@pytest.mark.parametrize("gtype", TYPES)
def test_one_topology_per_type(gtype):
    """Same vertex count, faces and panel outlines; vertex i at the same relative
    place on the same panel (its position normalised by the panel's bounding box
    moves little between samples of very different size)."""
    samples = [random_sample(gtype, seed, measure(body(b)), "coarse") for seed, b in zip(range(6), BODIES)]
    ref = samples[0]
    for s in samples[1:]:
        assert s.mesh.rest_cm.shape == ref.mesh.rest_cm.shape
        assert np.array_equal(s.mesh.faces, ref.mesh.faces)
        assert np.array_equal(s.mesh.vertex_panel, ref.mesh.vertex_panel)
        for pa, pb in zip(s.panels, ref.panels):
            assert pa.name == pb.name and np.array_equal(pa.outline, pb.outline)
        for st_a, st_b in zip(s.stitches, ref.stitches):
            assert np.array_equal(st_a.a, st_b.a) and np.array_equal(st_a.b, st_b.b)

    # vertex i sits at the same fraction of arc length along the same edge
    tpl = template(gtype, "coarse")

    def fractions(smp):
        out = []
        for topo in tpl.panels:
            for k, _ in enumerate(topo.edge_names):
                ids = tpl.edge_ids(topo.name, topo.edge_names[k])
                seg = np.linalg.norm(np.diff(smp.mesh.rest_cm[ids], axis=0), axis=1)
                out.append(np.cumsum(seg) / seg.sum())
        return np.concatenate(out)

    f0 = fractions(ref)
    for s in samples[1:]:
        # equal up to the chord error of curved edges at coarse resolution
        assert np.abs(fractions(s) - f0).max() < 0.03


def _closed_torso_z(sample, z_cm: float) -> float:
    """Where the chest ease is checked: the chest line, or the armhole bottom when
    a deep armhole cuts below it (above that, the sleeve covers the side of the
    torso and the bodice alone is not a closed ring)."""
    lows = [e.points[:, 1].min() for p in sample.pattern.panels if p.role == "torso"
            for e in p.edges if e.name.startswith("armhole")]
    return min([z_cm] + lows)


@pytest.mark.parametrize("gtype", TYPES)
@pytest.mark.parametrize("bkey", BODIES)
def test_ease_over_real_body(gtype, bkey):
    """Wherever the garment passes chest, waist or hip, its girth is at least the
    body's tape-measured girth (from the mesh) plus MIN_EASE."""
    b = body(bkey)
    m = measure(b)
    for label, values in parameter_sets(gtype, n_random=6, n_corners=6):
        s = make_sample(gtype, values, m, resolution="coarse")
        checked = 0
        for level, z in (("chest", _closed_torso_z(s, m.chest_z_cm)), ("waist", m.waist_z_cm), ("hip", m.hip_z_cm)):
            g = s.girth_at(z)
            if g == 0.0:
                continue  # the garment does not pass this level
            checked += 1
            need = girth_at(b, z) * (1.0 + MIN_EASE)
            assert g >= need - 0.05, (label, level, g, need)
        assert checked >= 1, label


def test_skirt_passes_hip_and_shirt_passes_chest_and_waist():
    m = measure(body("mean"))
    assert make_sample("skirt", None, m).girth_at(m.hip_z_cm) > 0
    shirt = make_sample("shirt", None, m)
    assert shirt.girth_at(m.chest_z_cm) > 0 and shirt.girth_at(m.waist_z_cm) > 0


@pytest.mark.parametrize("gtype", TYPES)
def test_seams_meet_in_the_frontal_layout(gtype):
    """The two sides of a front/back seam have the same shape: in the worn
    frontal layout vertex b[i] is vertex a[i] moved by one constant offset (zero
    but for the skirt, whose front is wider than its back by the balance)."""
    s = random_sample(gtype, 11, measure(body("seed:2")), "coarse")
    xyz = s.placement_cm()
    side = {p.name: p.side for p in s.pattern.panels}
    n = 0
    for st, ch in zip(s.pattern.stitches, s.stitches):
        if side[st.a.panel] != side[st.b.panel]:
            d = xyz[ch.a][:, [0, 2]] - xyz[ch.b][:, [0, 2]]
            assert np.abs(d - d[0]).max() < 1e-6, st.name
            if gtype != "skirt":
                assert np.abs(d).max() < 1e-6, st.name
            n += 1
    assert n >= 4


@pytest.mark.parametrize("gtype", TYPES)
def test_uvs_physical_and_consistent(gtype):
    """UVs are the rest positions in metres plus a fixed per-panel offset, so
    one texture lines up across samples; UV islands of different panels do not
    overlap for the reference garment."""
    tpl = template(gtype, "coarse")
    s1 = random_sample(gtype, 1, measure(body("seed:1")), "coarse")
    s2 = random_sample(gtype, 2, measure(body("corner:1")), "coarse")
    for s in (s1, s2):
        off = s.mesh.uv - s.mesh.rest_cm / 100.0
        assert np.allclose(off, tpl.uv_offsets_m[s.mesh.vertex_panel])
        # a triangle's UV area equals its cloth area (physical scale)
        a_uv, _ = triangle_quality(s.mesh.uv, s.mesh.faces)
        a_cm, _ = triangle_quality(s.mesh.rest_cm, s.mesh.faces)
        assert np.allclose(a_uv * 1e4, a_cm)
    ref = make_sample(gtype, None, None, resolution="coarse")
    boxes = []
    for i in range(len(ref.panels)):
        uv = ref.mesh.uv[ref.mesh.vertex_panel == i]
        boxes.append((uv.min(axis=0), uv.max(axis=0)))
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            (alo, ahi), (blo, bhi) = boxes[i], boxes[j]
            overlap = np.all(np.minimum(ahi, bhi) > np.maximum(alo, blo))
            assert not overlap, (ref.panels[i].name, ref.panels[j].name)


def test_parameter_validation_messages():
    with pytest.raises(ParameterError, match=r"length = 0\.9 is out of range \[0\.22, 0\.5\]"):
        make_sample("skirt", {"length": 0.9, **{s.name: s.default for s in specs(GARMENTS['skirt'].params_cls) if s.name != 'length'}})
    with pytest.raises(ParameterError, match="unknown .*'lenght'"):
        from_dict(GARMENTS["skirt"].params_cls, {"lenght": 0.3}, partial=True)
    with pytest.raises(ParameterError, match="missing"):
        from_dict(GARMENTS["kimono"].params_cls, {"length": 0.4})
    with pytest.raises(ParameterError, match="not a finite"):
        from_dict(GARMENTS["kimono"].params_cls, {"length": float("nan")}, partial=True)
    with pytest.raises(ParameterError, match="must be a number"):
        from_dict(GARMENTS["kimono"].params_cls, {"length": "long"}, partial=True)
    with pytest.raises(ParameterError, match="bend"):
        make_sample("shirt", None, None, {"bend": 1.0})
    with pytest.raises(GarmentError, match="unknown garment type 'dress'"):
        make_sample("dress")
    with pytest.raises(GarmentError, match="unknown resolution"):
        make_sample("shirt", resolution="ultra")


def test_seeded_sampling_is_deterministic():
    m = measure(body("seed:3"))
    a, b = random_sample("skirt", 42, m), random_sample("skirt", 42, m)
    c = random_sample("skirt", 43, m)
    assert a.params == b.params and a.material == b.material
    assert np.array_equal(a.mesh.rest_cm, b.mesh.rest_cm)
    assert a.params != c.params


@pytest.mark.parametrize("gtype", TYPES)
def test_exports_read_back(gtype, tmp_path):
    import ezdxf

    s = random_sample(gtype, 5, measure(body("seed:1")), "coarse")
    # SVG: one polygon per panel, whose points are the panel outline in the layout
    svg = tmp_path / "p.svg"
    svg.write_text(export.to_svg(s))
    root = ET.parse(svg).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    polys = root.findall(".//s:polygon", ns)
    assert len(polys) == len(s.pattern.panels)
    for poly, panel in zip(polys, s.pattern.panels):
        pts = np.array([[float(v) for v in p.split(",")] for p in poly.get("points").split()])
        assert len(pts) == len(panel.outline())
        # y is flipped in SVG, so the area keeps its size and changes sign
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        assert abs(-area - panel.area) < 1e-2 * panel.area
    labels = [t.text for t in root.findall(".//s:text", ns)]
    assert labels.count("A") == 2  # both sides of the first seam are labelled
    # DXF: a block per piece with a closed cut line on layer 1 of the panel's area (mm^2)
    dxf = tmp_path / "p.dxf"
    export.write_dxf(s, dxf)
    doc = ezdxf.readfile(str(dxf))
    for panel in s.pattern.panels:
        blk = doc.blocks.get(panel.name.upper())
        assert blk is not None
        cut = [e for e in blk if e.dxftype() == "LWPOLYLINE" and e.dxf.layer == "1"]
        assert len(cut) == 1 and cut[0].closed
        pts = np.array([p[:2] for p in cut[0].get_points()])
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        assert abs(area / 100.0 - panel.area) < 1e-3 * panel.area
        texts = [e.dxf.text for e in blk if e.dxftype() == "TEXT"]
        assert f"Piece Name: {panel.name}" in texts
    assert len(doc.modelspace().query("INSERT")) == len(s.pattern.panels)


def _cli(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "garment_ops.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_cli_pattern_writes_everything(tmp_path):
    out = tmp_path / "skirt"
    r = _cli("pattern", "skirt", "--seed", "4", "--body-seed", "9", "--resolution", "coarse", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    payload = json.loads(r.stdout)
    for name in ("pattern.svg", "pattern.dxf", "pattern.json", "panels.obj", "preview.png"):
        assert (out / name).stat().st_size > 0
    spec = json.loads((out / "pattern.json").read_text())
    assert spec["garment_type"] == "skirt" and spec["seed"] == 4
    assert len(spec["parameter_names"]) == 11 and set(spec["material"]) == {"stretch", "bend", "shear"}
    assert spec["vertex_count"] == payload["vertex_count"]
    n = spec["vertex_count"]
    covered = set()
    for p in spec["panels"]:
        covered.update(p["outline"])
    for st in spec["stitches"]:
        assert len(st["a"]) == len(st["b"]) and max(st["a"] + st["b"]) < n
        assert set(st["a"]) <= covered and set(st["b"]) <= covered
    gathers = [st["gather"] for st in spec["stitches"] if st["gather"] != 1.0]
    assert gathers and all(1.0 < g <= 1.6 for g in gathers)
    # panels.obj: flat mesh in cm with UVs, the template counts
    lines = (out / "panels.obj").read_text().splitlines()
    assert sum(l.startswith("v ") for l in lines) == n
    assert sum(l.startswith("vt ") for l in lines) == n
    assert sum(l.startswith("f ") for l in lines) == spec["face_count"]
    # the same parameters from pattern.json give the same pattern
    again = tmp_path / "again"
    r2 = _cli("pattern", "skirt", "--params", str(out / "pattern.json"), "--body-seed", "9", "--resolution", "coarse", "--out", str(again))
    assert r2.returncode == 0, r2.stderr
    spec2 = json.loads((again / "pattern.json").read_text())
    assert np.allclose(spec2["parameter_values"], spec["parameter_values"])
    assert spec2["material"] == spec["material"]


@pytest.mark.parametrize(
    "args, message",
    [
        (("pattern", "skirt", "--betas", "1,2,3"), "expected 10"),
        (("pattern", "skirt", "--betas", ",".join(["9"] * 10)), "out of range"),
        (("pattern", "shirt", "--material", "bend=2"), "bend = 2 is out of range"),
        (("pattern", "shirt", "--material", "bend"), "expected name=value"),
        (("pattern", "kimono", "--params", "/nonexistent/p.json"), "no such file"),
    ],
)
def test_cli_bad_input_is_one_clear_line(tmp_path, args, message):
    r = _cli(*args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and message in r.stderr


def test_cli_params_json():
    r = _cli("params", "shirt", "--json")
    assert r.returncode == 0
    rows = json.loads(r.stdout)["parameters"]
    assert len(rows) == 9 and all({"name", "low", "high", "unit", "doc"} <= set(x) for x in rows)
