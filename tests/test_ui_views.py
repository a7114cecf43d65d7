"""The designers' page's views beyond one design, in headless Chromium against the shared
service (the ``service`` group, see conftest's SHARED_GROUPS): the interpolation between
two designs, opening a saved design JSON, and the simulation with the export of the
simulated drape. Fixtures and helpers are test_ui's (skipped with it when Chromium or the
built page is missing); ``GARMENT_UI_URL`` runs them against a service that is already up,
and ``GARMENT_UPDATE_SCREENSHOTS=1`` rewrites dashboards/screenshots/interpolation.png."""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from test_ui import (  # noqa: F401 - browser, page and ui_url are fixtures
    REPO, SIMULATION_TIMEOUT_MS, browser, choose_skirt, expect, hook, page, set_slider, settle, shot, ui_url,
)

DESIGN_OF_PAGE = "() => { const s = window.__garment.state; return {type: s.type, params: s.params, material: s.material, betas: s.betas}; }"


def drape(page, design: dict) -> np.ndarray:
    """(V, 3) metres: the service's predicted drape of ``design`` (POST v1/drape from the page)."""
    return np.array(page.evaluate("""async (d) => {
        const r = await fetch('v1/drape', {method: 'POST', headers: {'Content-Type': 'application/json'}, body: JSON.stringify(d)});
        return (await r.json()).mesh.vertices; }""", design))


def floats(page, expr: str) -> np.ndarray:
    """(n, 3) from a page expression that yields a flat Float32Array / array of xyz."""
    return np.array(page.evaluate(f"() => Array.from({expr})"), np.float64).reshape(-1, 3)


def download(page, button: str, tmp_path: Path) -> Path:
    with page.expect_download() as dl:
        page.click(button)
    out = tmp_path / dl.value.suggested_filename
    dl.value.save_as(out)
    return out


def obj_vertices(path: Path) -> np.ndarray:
    return np.array([[float(x) for x in ln.split()[1:4]] for ln in path.read_text().splitlines() if ln.startswith("v ")])


def glb_positions(data: bytes) -> np.ndarray:
    """(n, 3) z-up metres from a binary glTF's POSITION accessor (written as x, z, -y)."""
    assert data[:4] == b"glTF"
    n_json = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n_json])
    binary = data[20 + n_json + 8:]
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    view = doc["bufferViews"][acc["bufferView"]]
    p = np.frombuffer(binary, "<f4", count=3 * acc["count"], offset=view.get("byteOffset", 0)).reshape(-1, 3)
    return np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1).astype(np.float64)


# ---------------------------------------------------------------- interpolation


def test_interpolation_between_two_designs(page, tmp_path):
    """A short skirt on one body (A = current) and a long, flared one on another (B from a
    saved file): both ends drawn as sketches, the slider's ends show A's and B's drapes, and
    the shown mesh moves from A to B monotonically along the way, without a request per move."""
    choose_skirt(page)
    set_slider(page, "garment", "length", 0.1)
    set_slider(page, "garment", "flare", 0.2)
    settle(page)
    page.click("#interp-set-a")
    a = page.evaluate(DESIGN_OF_PAGE)
    set_slider(page, "garment", "length", 0.9)
    set_slider(page, "garment", "flare", 0.8)
    set_slider(page, "body", "beta0", 0.75)
    settle(page)
    b = page.evaluate(DESIGN_OF_PAGE)
    (tmp_path / "long.json").write_text(json.dumps(b))
    page.set_input_files("#interp-file-b", str(tmp_path / "long.json"))
    page.wait_for_function("() => window.__garment.interp.count > 0")
    settle(page)
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    assert "current design" in page.text_content("#interp-label-a") and "long.json" in page.text_content("#interp-label-b")
    for w in ("a", "b"):  # each end drawn as a sketch: a decoded image with dark lines
        expect(page.locator(f"#interp-sketch-{w}")).to_be_visible()
        assert page.evaluate(f"() => document.getElementById('interp-sketch-{w}').naturalWidth") > 0
    expect(page.locator("#interp-t")).to_be_enabled()
    n = page.evaluate("() => window.__garment.interp.count")
    assert n >= 5

    va, vb = drape(page, a), drape(page, b)
    span = float(np.abs(va - vb).max())
    assert span > 0.02, "A and B should drape visibly apart"
    asked = []
    page.on("request", lambda r: asked.append(r.url) if "/v1/" in r.url else None)
    shown, versions = [], []
    for k in range(n):
        page.evaluate("(k) => { const el = document.getElementById('interp-t'); el.value = String(k); "
                      "el.dispatchEvent(new Event('input', {bubbles: true})); }", k)
        versions.append(page.evaluate("() => window.__garment.interp.version"))
        shown.append(floats(page, "window.__garment.interp.vertices()"))
    assert not asked, f"moving the slider asked the service: {asked[:3]}"
    assert all(v2 > v1 for v1, v2 in zip(versions, versions[1:]))
    # the ends are A's and B's own drapes (the latent code of a design decodes to its drape)
    tol = max(1e-3, 0.02 * span)
    assert np.abs(shown[0] - va).max() <= tol and np.abs(shown[-1] - vb).max() <= tol
    # along the slider the mesh leaves A and approaches B, step by step
    d_a = [float(np.sqrt(((s - va) ** 2).sum(1).mean())) for s in shown]
    d_b = [float(np.sqrt(((s - vb) ** 2).sum(1).mean())) for s in shown]
    slack = 0.01 * d_a[-1]
    assert all(y >= x - slack for x, y in zip(d_a, d_a[1:])), d_a
    assert all(y <= x + slack for x, y in zip(d_b, d_b[1:])), d_b
    assert d_a[n // 2] > 0.2 * d_a[-1] and d_b[n // 2] > 0.2 * d_b[0]  # the middle is neither end
    assert "t = 1.000" in page.text_content("#interp-t-value")
    page.evaluate("() => { const el = document.getElementById('interp-t'); el.value = '8'; "
                  "el.dispatchEvent(new Event('input', {bubbles: true})); }")
    page.locator(".interp-panel").scroll_into_view_if_needed()
    settle(page)
    shot(page, "11-interpolation")
    if os.environ.get("GARMENT_UPDATE_SCREENSHOTS"):  # the README's picture
        page.locator(".interp-panel").screenshot(path=str(REPO / "dashboards" / "screenshots" / "interpolation.png"))
    # A and B of different types: said, not interpolated
    page.select_option("#type", "kimono")
    settle(page)
    page.click("#interp-set-b")
    expect(page.locator("#status")).to_have_attribute("data-kind", "error")
    assert "two of one type" in page.text_content("#status")


# ---------------------------------------------------------------- open a saved design


def test_open_a_saved_design_and_refuse_a_bad_one(page, tmp_path):
    choose_skirt(page)
    set_slider(page, "garment", "flare", 0.8)
    set_slider(page, "material", "stretch", 0.3)
    set_slider(page, "body", "beta1", 0.7)
    settle(page)
    saved = hook(page)
    path = download(page, "#export-json", tmp_path)
    # the designer moves on: other values, another type
    set_slider(page, "garment", "flare", 0.1)
    set_slider(page, "body", "beta1", 0.2)
    page.select_option("#type", "kimono")
    settle(page)
    assert hook(page)["type"] == "kimono"

    shown = hook(page)["meshVersion"]
    page.set_input_files("#open-design", str(path))
    page.wait_for_function(f"() => window.__garment.meshVersion > {shown}")  # the file is read and draped
    settle(page)
    h = hook(page)
    assert h["errors"] == [] and h["type"] == "skirt" and page.input_value("#type") == "skirt"
    assert h["params"] == pytest.approx(saved["params"]) and h["material"] == pytest.approx(saved["material"])
    assert h["betas"] == pytest.approx(saved["betas"])
    assert h["checksum"] == pytest.approx(saved["checksum"], abs=1e-3)  # the same drape
    for group, values in (("garment", saved["params"]), ("body", dict(enumerate(saved["betas"])))):
        for name, v in values.items():
            param = f"beta{name}" if group == "body" else name
            el = page.locator(f'input[data-group="{group}"][data-param="{param}"]')
            lo, hi = float(el.get_attribute("min")), float(el.get_attribute("max"))
            assert abs(float(el.input_value()) - v) <= (hi - lo) / 500, (group, param)

    bad = {
        "notes.json": ("my notes, not a design", "is not JSON"),
        "list.json": ("[1, 2, 3]", "is not a design"),
        "mesh.json": (json.dumps({"vertices": [[0, 0, 0]], "faces": []}), 'no garment "type"'),
        "cloth.json": (json.dumps({"type": "tablecloth", "params": {}}), "does not know"),
        "long.json": (json.dumps({**json.loads(path.read_text()), "params": {"length": 99}}), "outside its range"),
        "betas.json": (json.dumps({**json.loads(path.read_text()), "betas": [0, 1]}), "list of 10 numbers"),
    }
    for k, (name, (text, says)) in enumerate(bad.items()):
        (tmp_path / name).write_text(text)
        page.set_input_files("#open-design", str(tmp_path / name))
        page.wait_for_function(f"() => window.__garment.errors.length > {k}")
        msg = page.evaluate("() => window.__garment.errors.at(-1)")
        assert msg.startswith("Open design: ") and name in msg and says in msg, msg
        assert page.text_content("#status") == msg and page.get_attribute("#status", "data-kind") == "error"
        settle(page)
        after = hook(page)  # nothing of the current design is lost
        assert (after["type"], after["params"], after["betas"], after["checksum"]) == (h["type"], h["params"], h["betas"], h["checksum"])


# ---------------------------------------------------------------- simulate and export it


def test_simulate_and_export_the_simulated_drape(page, tmp_path):
    choose_skirt(page)
    page.click("#simulate")
    label = page.locator("#sim-status")
    expect(page.locator("#sim-progress")).to_be_visible()
    expect(label).to_have_attribute("data-status", "done", timeout=SIMULATION_TIMEOUT_MS)
    settle(page)
    h = hook(page)
    assert h["view"] == "simulated" and h["vertices"] > 0
    expect(page.locator("#sim-quality")).to_be_visible()
    assert page.locator("#sim-quality tr").count() > 0
    shot(page, "08-simulated")
    sim = h["checksum"]
    page.click("#view-predicted")
    h2 = hook(page)
    assert h2["view"] == "predicted" and h2["checksum"] != sim
    page.click("#view-simulated")
    assert hook(page)["checksum"] == sim

    # the export buttons export what is shown: the simulated drape, named so
    assert "simulated drape" in page.text_content("#export-which")
    simulated = floats(page, "window.__garment.state.simulated.mesh.vertices")
    predicted = floats(page, "window.__garment.state.predicted.vertices")
    obj = download(page, "#export-obj", tmp_path)
    assert obj.name == "skirt-simulated.obj"
    assert "simulated drape" in page.text_content("#status")
    v = obj_vertices(obj)
    assert v.shape == simulated.shape and np.abs(v - simulated).max() <= 1e-6
    assert "garment-ops simulated skirt drape" in obj.read_text()[:200]
    if predicted.shape == simulated.shape:
        assert np.abs(v - predicted).max() > 1e-3  # not the predicted drape under another name
    glb = download(page, "#export-glb", tmp_path)
    assert glb.name == "skirt-simulated.glb"
    g = glb_positions(glb.read_bytes())
    assert g.shape == simulated.shape and np.abs(g - simulated).max() <= 2e-5
    # back on the prediction, the exports follow
    page.click("#view-predicted")
    assert "predicted drape" in page.text_content("#export-which")
    obj = download(page, "#export-obj", tmp_path)
    assert obj.name == "skirt-predicted.obj" and np.abs(obj_vertices(obj) - predicted).max() <= 1e-6
