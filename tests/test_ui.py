"""The designers' web page (dashboards/web) driven in headless Chromium against the real
service (the ``service`` fixture: Ray Serve, FastAPI, small skirt and kimono models).

Each test opens the page as a designer would: draws a sketch with the mouse and infers a
design, drags sliders and watches the drape change, uploads a sketch file, exports files,
retargets, and meets an API error (simulating, interpolating and opening a saved design:
test_ui_views). Mesh changes are read from the page's test
hook (``window.__garment``: vertex count, checksum, versions), not from pixels, but every
step also leaves a screenshot in ``$GARMENT_TEST_ARTIFACTS/ui/`` (default
``test-artifacts/ui/`` in the checkout, which ignores itself).

Skipped only when ``/usr/bin/chromium`` or the built page (``dashboards/web/dist``) is
missing; ``scripts/setup.sh`` provides both. ``GARMENT_UI_URL=http://host:port/`` runs the
tests against a service that is already up instead of starting one.
"""

from __future__ import annotations

import io
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
DIST = REPO / "dashboards" / "web" / "dist"

if not CHROMIUM.exists():
    pytest.skip(f"{CHROMIUM} is not installed (scripts/setup.sh installs it)", allow_module_level=True)
if not (DIST / "index.html").exists():
    pytest.skip(f"the web page is not built: {DIST / 'index.html'} is missing "
                "(cd dashboards/web && npm ci && npm run build)", allow_module_level=True)

from playwright.sync_api import Page, expect, sync_playwright  # noqa: E402

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(os.environ.get("GARMENT_TEST_ARTIFACTS", REPO / "test-artifacts")) / "ui"
TIMEOUT_MS = 60_000
SIMULATION_TIMEOUT_MS = 400_000  # test_ui_views simulates

expect.set_options(timeout=TIMEOUT_MS)  # the service shares two cores with the rest of the suite

SETTLED = "() => window.__garment && window.__garment.ready && window.__garment.inflight === 0"


def shot(page: Page, name: str) -> Path:
    """A full-page screenshot kept as a test artifact."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    ignore = ARTIFACTS.parent / ".gitignore"
    if ARTIFACTS.parent == REPO / "test-artifacts" and not ignore.exists():
        ignore.write_text("*\n")
    path = ARTIFACTS / f"{name}.png"
    page.evaluate("() => window.scrollTo(0, 0)")  # a sticky header would land mid-page otherwise
    page.screenshot(path=str(path), full_page=True)
    print(f"screenshot: {path}")
    return path


def settle(page: Page, timeout: float = TIMEOUT_MS) -> None:
    """Wait until the page has no request in flight or queued, then one frame more."""
    page.wait_for_function(SETTLED, timeout=timeout)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def hook(page: Page) -> dict:
    return page.evaluate("""() => { const g = window.__garment; return {
        vertices: g.vertexCount(), checksum: g.checksum(), meshVersion: g.meshVersion,
        bodyVersion: g.bodyVersion, type: g.state.type, params: g.state.params,
        material: g.state.material, betas: g.state.betas, view: g.state.view, errors: g.errors }; }""")


def set_slider(page: Page, group: str, name: str, fraction: float) -> float:
    """Move a slider to `fraction` of its travel the way a drag ends: value, input, change."""
    return page.evaluate(
        """([group, name, f]) => {
            const el = document.querySelector(`input[data-group="${group}"][data-param="${name}"]`);
            const lo = Number(el.min), hi = Number(el.max);
            el.value = String(lo + f * (hi - lo));
            el.dispatchEvent(new Event('input', {bubbles: true}));
            el.dispatchEvent(new Event('change', {bubbles: true}));
            return Number(el.value);
        }""", [group, name, fraction])


def draw_skirt(page: Page) -> None:
    """A skirt's outline with the mouse: waistband, flared sides, a curved hem."""
    box = page.locator("#sketch-canvas").bounding_box()
    x0, y0, w, h = box["x"], box["y"], box["width"], box["height"]

    def stroke(points):
        page.mouse.move(x0 + points[0][0] * w, y0 + points[0][1] * h)
        page.mouse.down()
        for px, py in points[1:]:
            page.mouse.move(x0 + px * w, y0 + py * h, steps=6)
        page.mouse.up()

    stroke([(0.36, 0.18), (0.64, 0.18)])                     # waist
    stroke([(0.36, 0.24), (0.64, 0.24)])                     # waistband seam
    stroke([(0.36, 0.18), (0.36, 0.24), (0.30, 0.5), (0.2, 0.8)])   # left side
    stroke([(0.64, 0.18), (0.64, 0.24), (0.70, 0.5), (0.8, 0.8)])   # right side
    stroke([(0.2, 0.8), (0.35, 0.84), (0.5, 0.85), (0.65, 0.84), (0.8, 0.8)])  # hem
    stroke([(0.45, 0.3), (0.42, 0.6), (0.4, 0.82)])          # a fold


DARK_PIXELS = """() => { const c = document.getElementById('sketch-canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let dark = 0, other = 0;
    for (let i = 0; i < d.length; i += 4) { const v = d[i] + d[i + 1] + d[i + 2];
        if (v < 150) dark++; else if (v < 750) other++; }
    return [dark, other]; }"""


def pointer_stroke(page: Page, kind: str, points) -> None:
    """A stroke of synthetic pointer events of pointerType `kind` ("pen", "touch"), with pressure."""
    page.evaluate("""([kind, pts]) => {
        const c = document.getElementById('sketch-canvas'); const r = c.getBoundingClientRect();
        const ev = (type, [x, y]) => c.dispatchEvent(new PointerEvent(type, {bubbles: true, cancelable: true,
            pointerId: 7, pointerType: kind, isPrimary: true, pressure: type === 'pointerup' ? 0 : 0.8,
            clientX: r.left + x * r.width, clientY: r.top + y * r.height, button: type === 'pointermove' ? -1 : 0}));
        ev('pointerdown', pts[0]); for (const p of pts.slice(1)) ev('pointermove', p); ev('pointerup', pts[pts.length - 1]);
    }""", [kind, points])


RECORD_UPLOADS = """(() => { window.__sent = []; const f = window.fetch;
    window.fetch = (url, init) => { if (init && init.body instanceof FormData) window.__sent.push(init.body.get('image'));
                                    return f(url, init); }; })()"""


def sent_image(page: Page) -> tuple[str, str]:
    """(MIME type, first 4 bytes in hex) of the last image the page sent (RECORD_UPLOADS)."""
    return tuple(page.evaluate("""async () => { const b = window.__sent[window.__sent.length - 1];
        const h = [...new Uint8Array(await b.slice(0, 4).arrayBuffer())].map(x => x.toString(16).padStart(2, '0')).join('');
        return [b.type, h]; }"""))


def skirt_png(path: Path) -> Path:
    """A sketch file as a designer would scan one: black outline on white, 600x800 px."""
    from PIL import Image, ImageDraw

    im = Image.new("RGB", (600, 800), "white")
    d = ImageDraw.Draw(im)
    d.line([(210, 120), (390, 120), (390, 160), (210, 160), (210, 120)], fill="black", width=4)
    d.line([(210, 160), (160, 420), (90, 680)], fill="black", width=4)
    d.line([(390, 160), (440, 420), (510, 680)], fill="black", width=4)
    d.line([(90, 680), (200, 705), (300, 712), (400, 705), (510, 680)], fill="black", width=4)
    d.line([(270, 200), (250, 450), (235, 700)], fill="black", width=3)
    buf = io.BytesIO()
    im.save(buf, "PNG")
    path.write_bytes(buf.getvalue())
    return path


def png_rgb(data: bytes):
    """PNG bytes -> (h, w, 3) uint8."""
    import numpy as np
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def canvas_png(page: Page) -> bytes:
    """The sketch canvas's own pixels (what the designer sees on it), as PNG bytes."""
    import base64

    url = page.evaluate("() => document.getElementById('sketch-canvas').toDataURL('image/png')")
    return base64.b64decode(url.split(",", 1)[1])


def sent_png(page: Page) -> bytes:
    """The last image the page sent to v1/sketch (RECORD_UPLOADS), as bytes."""
    import base64

    b64 = page.evaluate("""async () => { const b = window.__sent[window.__sent.length - 1];
        const u = new Uint8Array(await b.arrayBuffer()); let s = '';
        for (let i = 0; i < u.length; i += 8192) s += String.fromCharCode(...u.subarray(i, i + 8192));
        return btoa(s); }""")
    return base64.b64decode(b64)


def mannequin_mask(betas, side: int):
    """Where the body covers a side x side canvas at the sketch window's scale (the pure function)."""
    from garment_ops.body import make_body
    from garment_ops.sketch import SketchConfig
    from garment_ops.sketch.silhouette import silhouette_mask

    body = make_body(betas)
    return silhouette_mask(body.verts, body.faces, SketchConfig(size=side)), float(body.verts[:, 2].max())


def draw_skirt_on_mannequin(page: Page) -> None:
    """A knee-length A-line skirt drawn over the mean body's mannequin: waist at the waist
    joint's height (0.99 m), hem at the knee (0.48 m), in metres of the sketch window."""
    box = page.locator("#sketch-canvas").bounding_box()
    cx, cz, side = 0.0, 0.8, 1.6  # SketchConfig.window

    def at(x, z):
        return (box["x"] + (0.5 + (x - cx) / side) * box["width"], box["y"] + (0.5 - (z - cz) / side) * box["height"])

    def stroke(points):
        page.mouse.move(*at(*points[0]))
        page.mouse.down()
        for p in points[1:]:
            page.mouse.move(*at(*p), steps=6)
        page.mouse.up()

    stroke([(-0.14, 0.99), (0.14, 0.99)])                                  # waist
    stroke([(-0.145, 0.95), (0.145, 0.95)])                                # waistband seam
    for sgn in (-1, 1):                                                    # sides over the hips
        stroke([(sgn * 0.14, 0.99), (sgn * 0.145, 0.95), (sgn * 0.185, 0.84), (sgn * 0.23, 0.66), (sgn * 0.27, 0.48)])
    stroke([(-0.27, 0.48), (-0.14, 0.455), (0.0, 0.45), (0.14, 0.455), (0.27, 0.48)])  # hem
    stroke([(-0.06, 0.90), (-0.09, 0.68), (-0.11, 0.46)])                  # folds
    stroke([(0.07, 0.88), (0.10, 0.66), (0.12, 0.46)])


# ---------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def ui_url(request) -> str:
    url = os.environ.get("GARMENT_UI_URL")
    if url:
        return url if url.endswith("/") else url + "/"
    return request.getfixturevalue("service")["url"]


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, ui_url):
    """The page loaded with its default design draped; fails on any uncaught page error."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    pg = ctx.new_page()
    pg.set_default_timeout(TIMEOUT_MS)
    page_errors: list[str] = []
    pg.on("pageerror", lambda e: page_errors.append(str(e)))
    pg.add_init_script(RECORD_UPLOADS)
    pg.goto(ui_url)
    settle(pg)
    assert hook(pg)["vertices"] > 0, pg.text_content("#status")
    yield pg
    ctx.close()
    assert not page_errors, f"uncaught errors in the page: {page_errors}"


def choose_skirt(page: Page) -> None:
    page.select_option("#type", "skirt")
    settle(page)
    assert hook(page)["type"] == "skirt"


# ---------------------------------------------------------------- tests


def test_page_loads_with_a_default_drape(page, ui_url):
    h = hook(page)
    assert h["vertices"] > 0 and h["bodyVersion"] >= 1
    assert page.locator("#viewer canvas").count() == 1
    types = page.eval_on_selector_all("#type option", "os => os.map(o => [o.value, o.disabled])")
    assert ("skirt", False) in [tuple(t) for t in types]
    # every parameter of the type, of the material and every beta has its slider
    schema = page.evaluate("() => window.__garment.state.schema")
    for p in schema["types"][h["type"]]["params"]:
        el = page.locator(f'input[data-group="garment"][data-param="{p["name"]}"]')
        assert el.count() == 1
        assert p["doc"] in el.locator("xpath=..").get_attribute("title")  # the meaning as a tooltip
    for p in schema["material"]:
        assert page.locator(f'input[data-group="material"][data-param="{p["name"]}"]').count() == 1
    assert page.locator('input[data-group="body"]').count() == schema["body"]["n_betas"]
    expect(page.locator("#pattern svg")).to_be_visible()
    shot(page, "00-loaded")


def test_draw_and_infer(page):
    choose_skirt(page)
    before = hook(page)
    # pen and touch draw too; undo takes a stroke back, clear leaves a white canvas
    blank = page.evaluate(DARK_PIXELS)  # the mannequin alone: light grey, nothing dark
    assert blank[0] == 0 and blank[1] > 0
    pointer_stroke(page, "pen", [(0.1, 0.1), (0.3, 0.2), (0.5, 0.1)])
    pen = page.evaluate(DARK_PIXELS)[0]
    pointer_stroke(page, "touch", [(0.1, 0.9), (0.5, 0.95)])
    assert page.evaluate(DARK_PIXELS)[0] > pen > 0
    page.click("#undo")
    assert page.evaluate(DARK_PIXELS)[0] == pen
    page.click("#clear")
    assert page.evaluate(DARK_PIXELS) == blank
    draw_skirt(page)
    dark, _ = page.evaluate(DARK_PIXELS)
    width = page.evaluate("() => document.getElementById('sketch-canvas').width")
    assert dark > 3 * width  # black strokes about 3 px wide (in CSS pixels) over the outline's length
    shot(page, "01-drawn")
    with page.expect_request(lambda r: "/v1/sketch" in r.url) as sent:
        page.click("#infer")
    req = sent.value
    assert req.method == "POST" and req.url.endswith("v1/sketch?type=skirt")
    assert req.headers["content-type"].startswith("multipart/form-data")
    assert sent_image(page) == ("image/png", "89504e47")  # the canvas as PNG in the field "image"
    expect(page.locator("#normalised-sketch")).to_be_visible()
    settle(page)
    after = hook(page)
    assert after["vertices"] > 0
    assert after["meshVersion"] > before["meshVersion"]
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    # the normalised sketch is a decoded image, and the sliders show the inferred values
    assert page.evaluate("() => document.getElementById('normalised-sketch').naturalWidth") > 0
    for name, value in after["params"].items():
        el = page.locator(f'input[data-group="garment"][data-param="{name}"]')
        lo, hi = float(el.get_attribute("min")), float(el.get_attribute("max"))
        assert abs(float(el.input_value()) - value) <= (hi - lo) / 500 + 1e-9, name
    for i, b in enumerate(after["betas"]):
        el = page.locator(f'input[data-group="body"][data-param="beta{i}"]')
        assert abs(float(el.input_value()) - b) <= 0.01
    expect(page.locator("#pattern svg")).to_be_visible()
    shot(page, "02-inferred")


def test_sliders_change_the_drape_and_body(page):
    choose_skirt(page)
    h0 = hook(page)
    # a garment parameter set the way a drag ends
    set_slider(page, "garment", "length", 0.95)
    settle(page)
    h1 = hook(page)
    assert h1["checksum"] != h0["checksum"] and h1["meshVersion"] > h0["meshVersion"]
    assert h1["params"]["length"] > h0["params"]["length"]
    shot(page, "03-longer")

    # a real drag on a material slider (log scale): the value follows the mouse
    stretch = page.locator('input[data-group="material"][data-param="stretch"]')
    box = stretch.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    for k in range(1, 11):  # a drag of ten moves; stale answers are dropped, the last one wins
        page.mouse.move(box["x"] + box["width"] * (0.5 - 0.04 * k), box["y"] + box["height"] / 2)
    page.mouse.up()
    settle(page)
    h2 = hook(page)
    assert h2["material"]["stretch"] < h1["material"]["stretch"]
    lo = next(m for m in page.evaluate("() => window.__garment.state.schema.material") if m["name"] == "stretch")["low"]
    assert h2["material"]["stretch"] >= lo

    # a body beta: the body and the garment both update
    set_slider(page, "body", "beta0", 0.9)
    settle(page)
    h3 = hook(page)
    assert h3["bodyVersion"] > h2["bodyVersion"]
    assert h3["checksum"] != h2["checksum"]
    assert h3["betas"][0] > h2["betas"][0] + 0.1
    # many quick moves end on the last value's drape
    for f in (0.1, 0.3, 0.5, 0.7, 0.2):
        set_slider(page, "garment", "flare", f)
    settle(page)
    h4 = hook(page)
    drape_of_last = page.evaluate("""async () => {
        const {state} = window.__garment;
        const r = await fetch('v1/drape', {method: 'POST', headers: {'Content-Type': 'application/json'},
            body: JSON.stringify({type: state.type, params: state.params, material: state.material, betas: state.betas})});
        const m = (await r.json()).mesh.vertices;
        let s = 0; let i = 0;
        for (const v of m) for (const x of v) { s += Math.fround(x) * ((i % 7) + 1); i++; }
        return Math.round(s * 1e6) / 1e6; }""")
    assert h4["checksum"] == pytest.approx(drape_of_last, abs=1e-3)
    page.click("#texture-checks")
    page.fill("#fabric-color", "#b63b5a")
    settle(page)
    shot(page, "04-body-and-checks")


def test_upload_a_sketch_file(page, tmp_path):
    choose_skirt(page)
    before = hook(page)
    page.set_input_files("#sketch-file", str(skirt_png(tmp_path / "skirt.png")))
    expect(page.locator("#normalised-sketch")).to_be_visible()
    settle(page)
    after = hook(page)
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    assert after["vertices"] > 0 and after["meshVersion"] > before["meshVersion"]
    assert page.evaluate(DARK_PIXELS)[0] > 0  # the upload is shown on the canvas
    assert sent_image(page) == ("image/png", "89504e47")
    shot(page, "05-uploaded")

    # a JPEG scan is sent as it is
    from PIL import Image

    jpg = tmp_path / "skirt.jpg"
    Image.open(tmp_path / "skirt.png").save(jpg, "JPEG", quality=85)
    src = page.get_attribute("#normalised-sketch", "src")
    page.set_input_files("#sketch-file", str(jpg))
    page.wait_for_function("() => window.__sent && window.__sent.length === 2")
    assert sent_image(page)[1] == "ffd8ffe0"  # the file as it is, not re-encoded
    settle(page)
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    assert page.get_attribute("#normalised-sketch", "src") != src or hook(page)["meshVersion"] > after["meshVersion"]


def test_exports(page, tmp_path):
    choose_skirt(page)
    set_slider(page, "garment", "flare", 0.8)
    settle(page)
    h = hook(page)

    def fetch(button: str) -> Path:
        with page.expect_download() as dl:
            page.click(button)
        d = dl.value
        out = tmp_path / d.suggested_filename
        d.save_as(out)
        return out

    obj = fetch("#export-obj")
    assert obj.suffix == ".obj"
    lines = obj.read_text().splitlines()
    v = [ln for ln in lines if ln.startswith("v ")]
    vt = [ln for ln in lines if ln.startswith("vt ")]
    f = [ln for ln in lines if ln.startswith("f ")]
    assert len(v) == h["vertices"] and len(vt) == len(v) and len(f) > 0
    assert all(len(ln.split()) == 4 and "/" in ln for ln in f)
    assert max(int(tok.split("/")[0]) for ln in f for tok in ln.split()[1:]) <= len(v)

    design = json.loads(fetch("#export-json").read_text())
    assert design["type"] == "skirt" and len(design["betas"]) == len(h["betas"])
    assert design["params"] == pytest.approx(h["params"]) and set(design["material"]) == set(h["material"])

    svg = fetch("#export-svg").read_text()
    assert "<svg" in svg[:500]
    dxf = fetch("#export-dxf").read_text()
    assert "SECTION" in dxf and "EOF" in dxf
    glb = fetch("#export-glb").read_bytes()
    assert glb[:4] == b"glTF"
    assert page.get_attribute("#status", "data-kind") == "ok"


def test_api_error_is_shown(page, tmp_path):
    choose_skirt(page)
    bad = tmp_path / "notes.png"
    bad.write_text("these are my notes, not a drawing\n")
    page.set_input_files("#sketch-file", str(bad))
    status = page.locator("#status")
    expect(status).to_have_attribute("data-kind", "error")
    settle(page)
    text = status.text_content()
    assert text.startswith("Infer:") and len(text) > len("Infer: ") + 10, text
    # the page is still there and still works
    expect(page.locator("#sketch-canvas")).to_be_visible()
    assert hook(page)["vertices"] > 0
    shot(page, "06-api-error")
    # an out-of-range value sent by hand gets the service's sentence, not a blank page
    msg = page.evaluate("""async () => {
        const r = await fetch('v1/drape', {method: 'POST', headers: {'Content-Type': 'application/json'},
                                          body: JSON.stringify({type: 'skirt', params: {length: 99}})});
        return [r.status, (await r.json()).detail]; }""")
    assert 400 <= msg[0] < 500 and msg[1]
    # an empty canvas: the page says what to do
    page.click("#clear")
    page.click("#infer")
    expect(status).to_have_attribute("data-kind", "error")
    assert "sketch" in status.text_content().lower()


def test_retarget(page):
    choose_skirt(page)
    page.click("#retarget")
    settle(page)
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    expect(page.locator("#retarget-results li")).to_have_count(3)
    for li in page.locator("#retarget-results li").all_text_contents():
        assert "style distance" in li
    res = page.evaluate("() => window.__garment.state.retarget.map(r => [r.mesh.vertices.length, r.style_distance, r.naive_style_distance])")
    assert all(n > 0 and d >= 0 and nd >= 0 for n, d, nd in res)
    assert page.locator("#retarget-view canvas").count() == 1
    page.locator("#retarget-view").scroll_into_view_if_needed()
    shot(page, "07-retarget")


# ---------------------------------------------------------------- the mannequin


def test_the_mannequin_is_drawn_at_the_sketch_windows_scale_and_follows_the_body(page):
    """The canvas shows the body's silhouette in light grey exactly where the service's
    framing puts the body (the pure function's mask at the canvas's size), nothing far
    outside it, and a body slider moves it."""
    from scipy.ndimage import binary_dilation, binary_erosion

    choose_skirt(page)
    m = page.evaluate("() => window.__garment.state.mannequin")
    assert m["window"] == [0.0, 0.8, 1.6] and m["size"] == 224 and m["px_per_m"] == 140.0
    assert page.evaluate("() => window.__garment.mannequinVersion") >= 1
    assert page.evaluate(DARK_PIXELS)[0] == 0  # faint: no pixel near the ink threshold

    def check(betas):
        img = png_rgb(canvas_png(page))
        side = img.shape[0]
        mask, height = mannequin_mask(betas, side)
        grey = img.min(axis=2) < 250
        assert not (grey & ~binary_dilation(mask, iterations=3)).any(), "mannequin pixels far off the body"
        inner = binary_erosion(mask, iterations=3)
        assert inner.sum() > 0.05 * side * side and grey[inner].mean() > 0.99
        rows = np.flatnonzero(grey.any(axis=1))
        assert rows.max() >= side - 3  # the feet on the window's bottom edge
        return img, rows.min(), height

    img0, top0, _ = check(hook(page)["betas"])
    assert top0 <= 1  # the mean body (1.61 m) reaches over the 1.6 m window's top
    v0 = page.evaluate("() => window.__garment.mannequinVersion")
    set_slider(page, "body", "beta0", 0.1)  # beta0 = -0.8: a shorter body
    page.wait_for_function(f"() => window.__garment.mannequinVersion > {v0}")
    settle(page)
    betas = hook(page)["betas"]
    assert betas[0] < -0.5
    img1, top1, height1 = check(betas)
    assert (img0 != img1).any(axis=2).sum() > 1000
    side = img1.shape[0]
    assert abs(top1 - (side - side / 1.6 * height1)) <= 3  # its height at the window's px per metre
    shot(page, "09-mannequin-short-body")


def test_the_drawing_sent_has_no_mannequin_and_body_and_material_are_marked(page):
    choose_skirt(page)
    for g in ("body", "material", "garment"):
        expect(page.locator(f"#not-read-{g}")).to_be_hidden()
    draw_skirt_on_mannequin(page)
    shown = canvas_png(page)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / "mannequin_canvas.png").write_bytes(shown)
    if os.environ.get("GARMENT_UPDATE_SCREENSHOTS"):  # the README's picture (dashboards/screenshots)
        (REPO / "dashboards" / "screenshots").mkdir(exist_ok=True)
        (REPO / "dashboards" / "screenshots" / "mannequin_canvas.png").write_bytes(shown)
    page.click("#infer")
    expect(page.locator("#normalised-sketch")).to_be_visible()
    settle(page)
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    # the drawing alone went out: white wherever the canvas shows only the mannequin
    sent, seen = png_rgb(sent_png(page)), png_rgb(shown)
    assert sent.shape == seen.shape
    from scipy.ndimage import binary_dilation

    # the mannequin's fill (#ececec) a few px away from any stroke (whose anti-aliased fringe
    # may differ by a pixel between the shown and the sent canvas)
    ink = seen.max(axis=2) < 128
    only_mannequin = (seen == 0xEC).all(axis=2) & ~binary_dilation(ink, iterations=5)
    assert only_mannequin.sum() > 5000
    assert (sent[only_mannequin] == 255).all()
    assert (sent[ink].max(axis=1) < 128).mean() > 0.99  # and every stroke
    assert page.evaluate("() => window.__garment.state.inferred.framing") == "canvas"
    # body shape and material are marked as not read from the sketch, the pattern is not
    for g in ("body", "material"):
        mark = page.locator(f"#not-read-{g}")
        expect(mark).to_be_visible()
        assert mark.text_content() == "not read from the sketch"
        assert "front sketch does not show" in mark.get_attribute("title")
        assert "training set's mean" in mark.get_attribute("title")
    expect(page.locator("#not-read-garment")).to_be_hidden()
    shot(page, "10-not-read-marks")
    set_slider(page, "body", "beta1", 0.6)  # the designer sets the body: it is theirs now
    settle(page)
    expect(page.locator("#not-read-body")).to_be_hidden()
    expect(page.locator("#not-read-material")).to_be_visible()


def test_fit_drawing_to_window(page):
    choose_skirt(page)
    page.check("#fit-drawing")
    assert page.evaluate(DARK_PIXELS) == [0, 0]  # no mannequin: its scale no longer matters
    draw_skirt(page)
    with page.expect_request(lambda r: "/v1/sketch" in r.url) as sent:
        page.click("#infer")
    assert sent.value.url.endswith("v1/sketch?type=skirt&fit=true")
    settle(page)
    assert page.get_attribute("#status", "data-kind") == "ok", page.text_content("#status")
    assert page.evaluate("() => window.__garment.state.inferred.framing") == "fit"
    assert "scaled to fill" in page.text_content("#normalised-caption")
    page.uncheck("#fit-drawing")
    page.click("#clear")
    assert page.evaluate(DARK_PIXELS)[1] > 0  # the mannequin is back
