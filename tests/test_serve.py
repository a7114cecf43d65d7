"""The designers' service as a client sees it: a real Ray Serve app (``garment serve``) on a
loopback port with small models from an MLflow registry (conftest's ``service``).

Every endpoint's happy path and its bad inputs (oversized and malformed uploads, a
decompression bomb, out-of-range values, unknown types and names), the simulation
hand-off, a model alias swap while requests run (none dropped), and ``garment serve``'s
one-line errors."""

import base64
import io
import json
import struct
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest

pytest.importorskip("ray")
pytest.importorskip("fastapi")
pytest.importorskip("torch")

from conftest import REPO, free_port, register_models, train_small  # noqa: E402

MEAN = [0.0] * 10


def call(url: str, path: str, body=None, *, method=None, ctype="application/json", raw: bytes | None = None,
         headers: dict | None = None, timeout: float = 120):
    """(status, parsed JSON or bytes, content type)."""
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(url + path.lstrip("/"), data=data, method=method or ("POST" if data is not None else "GET"))
    if data is not None and ctype:
        req.add_header("Content-Type", ctype)
    for k, v in (headers or {}).items():
        req.add_header(k, v)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            status, payload, ct = r.status, r.read(), r.headers.get("Content-Type", "")
    except urllib.error.HTTPError as e:
        status, payload, ct = e.code, e.read(), e.headers.get("Content-Type", "")
    if ct.startswith("application/json"):
        payload = json.loads(payload)
    return status, payload, ct


def multipart(field: str, filename: str, content: bytes, ctype: str = "image/png") -> tuple[bytes, str]:
    b = "----garmenttest7d1f"
    body = (f"--{b}\r\nContent-Disposition: form-data; name=\"{field}\"; filename=\"{filename}\"\r\n"
            f"Content-Type: {ctype}\r\n\r\n").encode() + content + f"\r\n--{b}--\r\n".encode()
    return body, f"multipart/form-data; boundary={b}"


def sketch_png(garment_type: str = "skirt", size: int = 480, fmt: str = "PNG") -> bytes:
    """A rendered sketch of a default garment placed on the mean body, as an upload."""
    from PIL import Image

    from garment_ops.body import make_body
    from garment_ops.drape.placement import place, sew, weld_output
    from garment_ops.patterns import make_sample
    from garment_ops.sketch import SketchConfig, render_sketch
    from garment_ops.sketch.io import to_uint8

    s = make_sample(garment_type, None, None, None, "coarse")
    sewn = sew(s)
    x, _ = place(s, sewn, make_body().verts)
    v, _ = weld_output(sewn, x)
    img = to_uint8(render_sketch(v, np.asarray(s.mesh.faces), SketchConfig(size=size)))
    buf = io.BytesIO()
    Image.fromarray(img).convert("RGB").save(buf, format=fmt)
    return buf.getvalue()


@pytest.fixture(scope="module")
def png():
    return sketch_png()


def check_mesh(mesh: dict, n_verts: int | None = None):
    v, f, uv = np.asarray(mesh["vertices"]), np.asarray(mesh["faces"]), np.asarray(mesh["uv"])
    assert v.ndim == 2 and v.shape[1] == 3 and np.isfinite(v).all()
    assert f.ndim == 2 and f.shape[1] == 3 and f.min() >= 0 and f.max() < len(v)
    assert uv.shape == (len(v), 2)
    if n_verts is not None:
        assert len(v) == n_verts
    # a garment on a standing body: a metre or so tall at most, above the floor
    assert 0.1 < np.ptp(v[:, 2]) < 1.5 and v[:, 2].min() > 0.2
    return v


# ---------------------------------------------------------------- metadata


def test_health_readiness_and_types(service):
    url = service["url"]
    assert call(url, "healthz")[:2] == (200, {"status": "ok"})
    st, ready, _ = call(url, "readyz")
    assert st == 200 and ready["ready"] is True
    assert {t: m["version"] for t, m in ready["models"].items()} == service["versions"]
    assert all(m["alias"] == "production" for m in ready["models"].values())
    st, types, _ = call(url, "v1/types")
    assert st == 200
    from garment_ops.patterns import params as P
    from garment_ops.patterns.sample import GARMENTS

    for t, g in GARMENTS.items():
        assert [p["name"] for p in types["types"][t]["params"]] == list(P.names(g.params_cls))
        for p in types["types"][t]["params"]:
            assert set(p) >= {"name", "low", "high", "default", "unit", "doc"} and p["low"] <= p["default"] <= p["high"]
    assert types["types"]["skirt"]["loaded"] and types["types"]["kimono"]["loaded"]
    assert types["types"]["shirt"]["loaded"] is False  # no shirt model registered here
    assert [m["name"] for m in types["material"]] == ["stretch", "bend", "shear"]
    assert types["body"]["n_betas"] == 10 and types["body"]["bound"] > 0
    st, spec, _ = call(url, "openapi.json")
    assert st == 200 and {"/v1/sketch", "/v1/drape", "/v1/interpolate", "/v1/retarget", "/v1/pattern",
                          "/v1/simulate", "/v1/simulate/{job_id}", "/v1/types", "/healthz", "/readyz"} <= set(spec["paths"])


# ---------------------------------------------------------------- drape


def test_drape_is_the_models_prediction_and_follows_the_parameters(service):
    from garment_ops.learn.model import GarmentModel

    url = service["url"]
    model = GarmentModel.load(service["dirs"]["skirt"])
    design = {"type": "skirt", "params": {"length": 0.45, "flare": 1.9}, "material": {"bend": 3e-6},
              "betas": [0.8, -0.5, 0.2, 0, 0, 0, 0, 0, 0, 0]}
    st, a, _ = call(url, "v1/drape", design)
    assert st == 200, a
    v = check_mesh(a["mesh"], model.pca.mean.size // 3)
    # the full design comes back, defaults filled in
    assert a["params"]["length"] == 0.45 and len(a["params"]) == model.space.d_garment
    assert a["material"]["bend"] == 3e-6 and a["model_version"] == service["versions"]["skirt"]
    ref, _ = model.resolve_contact(model.from_params(a["params"], a["material"], np.array(design["betas"])),
                                   np.array(design["betas"]))  # moved out of the body, as served
    np.testing.assert_allclose(v, ref, atol=2e-5)  # the registry's model, rounded to 10 µm
    assert call(url, "v1/drape", design)[1]["mesh"] == a["mesh"]  # same design, same mesh
    st, b, _ = call(url, "v1/drape", {**design, "params": {"length": 0.25, "flare": 1.9}})
    assert st == 200
    shorter = np.asarray(b["mesh"]["vertices"])
    assert shorter[:, 2].min() > v[:, 2].min()  # a shorter skirt ends higher up
    assert np.abs(shorter - v).mean() > 0.003

    st, glb, ct = call(url, "v1/drape?format=glb", design)
    assert st == 200 and ct.startswith("model/gltf-binary") and glb[:4] == b"glTF"
    import trimesh

    m = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh")
    assert len(m.vertices) == len(v)
    np.testing.assert_allclose(np.sort(m.vertices[:, 1]), np.sort(v[:, 2]), atol=1e-4)  # glTF is y-up


@pytest.mark.parametrize("body,status,needle", [
    ({"type": "skirt", "params": {"length": 4.0}}, 422, "length = 4 is out of range"),
    ({"type": "skirt", "params": {"lenght": 0.3}}, 422, "unknown SkirtParams parameter"),
    ({"type": "skirt", "material": {"bend": 1.0}}, 422, "bend = 1 is out of range"),
    ({"type": "skirt", "betas": [0.0] * 9}, 422, "betas"),
    ({"type": "skirt", "betas": [9.0] + [0.0] * 9}, 422, "betas[0] = 9 is out of range"),
    ({"type": "skirt", "params": {"length": "long"}}, 422, "params.length"),
    ({"type": "dress"}, 422, "type"),
    ({"type": "shirt"}, 404, "no model is served for garment type 'shirt'"),
    ({"type": "skirt", "colour": "red"}, 422, "colour"),
    ({}, 422, "type"),
])
def test_drape_bad_inputs_are_4xx_naming_the_problem(service, body, status, needle):
    st, out, ct = call(service["url"], "v1/drape", body)
    assert st == status and ct.startswith("application/json"), out
    assert needle in out["detail"], out
    assert "Traceback" not in out["detail"]


@pytest.mark.parametrize("raw,ctype,needle", [
    (b'{"type": "skirt", "params": {"length": NaN}}', "application/json", "params.length"),
    (b'{"type": "skirt", "params": {"length": Infinity}}', "application/json", "params.length"),
    (b'{"type": "skirt", ', "application/json", "JSON"),
    (b"\xff\xfe\x00garbage", "application/json", "JSON"),
    (b"type=skirt", "application/x-www-form-urlencoded", ""),
])
def test_malformed_bodies_are_422(service, raw, ctype, needle):
    st, out, _ = call(service["url"], "v1/drape", raw=raw, ctype=ctype)
    assert st == 422, out
    assert needle.lower() in out["detail"].lower()


def test_body_mesh(service):
    st, out, _ = call(service["url"], "v1/body", {"betas": [1.0] + [0.0] * 9})
    assert st == 200
    v, f = np.asarray(out["mesh"]["vertices"]), np.asarray(out["mesh"]["faces"])
    assert v.shape == (13348, 3) and f.max() < len(v) and 1.4 < np.ptp(v[:, 2]) < 2.1
    assert call(service["url"], "v1/body", {"betas": [5.0] * 10})[0] == 422


def test_body_silhouette(service):
    """GET v1/body/silhouette: the mannequin of the UI's canvas, the body's outline in the
    sketch window (pixels of the 224 px sketch, 140 px/m, feet on the bottom edge)."""
    from garment_ops.body import make_body
    from garment_ops.sketch.silhouette import silhouette_outline

    betas = [-1.0] + [0.0] * 9
    st, out, _ = call(service["url"], "v1/body/silhouette?betas=" + ",".join(map(str, betas)))
    assert st == 200, out
    assert out["size"] == 224 and out["px_per_m"] == 140.0 and out["window"] == [0.0, 0.8, 1.6]
    body = make_body(betas)
    assert out["height_m"] == pytest.approx(float(body.verts[:, 2].max()), abs=1e-3)
    pts = np.concatenate([np.asarray(p) for p in out["polygons"]])
    assert pts[:, 1].max() == pytest.approx(224, abs=0.5)
    assert abs(224 - pts[:, 1].min() - 140 * out["height_m"]) <= 2
    want = silhouette_outline(body.verts, body.faces)
    assert [len(p) for p in out["polygons"]] == [len(p) for p in want]
    st2, mean, _ = call(service["url"], "v1/body/silhouette")  # no betas: the mean body
    assert st2 == 200 and mean["betas"] == [0.0] * 10 and mean["polygons"] != out["polygons"]
    assert call(service["url"], "v1/body/silhouette?type=skirt")[0] == 200
    for bad in ("betas=1,2", "betas=a,b", "betas=nan,0,0,0,0,0,0,0,0,0", "betas=" + ",".join(["5"] * 10),
                "type=bogus"):
        st, out, _ = call(service["url"], "v1/body/silhouette?" + bad)
        assert st == 422 and out["detail"], (bad, out)


# ---------------------------------------------------------------- sketch


def test_sketch_to_garment_by_upload_and_by_base64(service, png):
    from PIL import Image

    url = service["url"]
    body, ctype = multipart("image", "skirt.png", png)
    st, a, _ = call(url, "v1/sketch?type=skirt", raw=body, ctype=ctype)
    assert st == 200, a
    check_mesh(a["mesh"])
    types = call(url, "v1/types")[1]
    for spec in types["types"]["skirt"]["params"]:
        assert spec["low"] <= a["params"][spec["name"]] <= spec["high"]
        assert a["units"][spec["name"]] == spec["unit"]
    assert set(a["material"]) == {"stretch", "bend", "shear"} and len(a["betas"]) == 10
    # honest targets: what a front sketch cannot show is said so, and the framing is named
    assert set(a["not_read_from_sketch"]) == {"betas", "material"} and a["framing"] == "canvas"
    sk = Image.open(io.BytesIO(base64.b64decode(a["sketch_png_base64"])))
    assert sk.size == (224, 224)
    ink = np.asarray(sk.convert("L")) < 128
    assert 0.005 < ink.mean() < 0.2  # strokes, redrawn in the rendered sketches' style
    # the same picture as JSON gives the same answer; so does a JPEG of it, nearly
    st, b, _ = call(url, "v1/sketch?type=skirt", {"image_base64": base64.b64encode(png).decode()})
    assert st == 200 and b["params"] == a["params"] and b["mesh"] == a["mesh"]
    jpg = sketch_png(fmt="JPEG")
    body, ctype = multipart("image", "skirt.jpg", jpg, "image/jpeg")
    st, c, _ = call(url, "v1/sketch?type=skirt", raw=body, ctype=ctype)
    assert st == 200
    assert abs(c["params"]["length"] - a["params"]["length"]) < 0.05
    st, glb, ct = call(url, "v1/sketch?type=skirt&format=glb", raw=multipart("image", "s.png", png)[0], ctype=ctype)
    assert st == 200 and glb[:4] == b"glTF"


def png_claiming(w: int, h: int) -> bytes:
    """A tiny PNG whose header claims w x h pixels (a decompression bomb's header)."""
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)  # noqa: E731
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def blank_png(w=300, h=300) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (w, h), "white").save(buf, format="PNG")
    return buf.getvalue()


@pytest.mark.parametrize("case", ["not_image", "bomb", "too_many_bytes", "blank", "no_field", "wrong_field",
                                  "bad_base64", "json_shape", "content_type", "unknown_type", "unserved_type",
                                  "empty_file", "truncated_png"])
def test_sketch_bad_uploads(service, png, case):
    url = service["url"]
    path = "v1/sketch?type=skirt"
    if case == "not_image":
        raw, ctype = multipart("image", "notes.png", b"these are not pixels\n" * 20)
        want, needle = 422, "not a readable image"
    elif case == "bomb":
        raw, ctype = multipart("image", "bomb.png", png_claiming(60000, 60000))
        want, needle = 413, "megapixels accepted"
    elif case == "too_many_bytes":
        raw, ctype = multipart("image", "big.png", png + b"\0" * (9 * 2**20))
        want, needle = 413, "MiB"
    elif case == "blank":
        raw, ctype = multipart("image", "blank.png", blank_png())
        want, needle = 422, "no strokes"
    elif case == "no_field":
        raw, ctype = b"--x--\r\n", "multipart/form-data; boundary=x"
        want, needle = 422, "image"
    elif case == "wrong_field":
        raw, ctype = multipart("picture", "s.png", png)
        want, needle = 422, 'named "image"'
    elif case == "bad_base64":
        raw, ctype = json.dumps({"image_base64": "%%%not base64%%%"}).encode(), "application/json"
        want, needle = 422, "base64"
    elif case == "json_shape":
        raw, ctype = json.dumps({"image": "x"}).encode(), "application/json"
        want, needle = 422, "image_base64"
    elif case == "content_type":
        raw, ctype = png, "image/png"
        want, needle = 415, "multipart"
    elif case == "unknown_type":
        path, (raw, ctype) = "v1/sketch?type=dress", multipart("image", "s.png", png)
        want, needle = 422, "type"
    elif case == "unserved_type":
        path, (raw, ctype) = "v1/sketch?type=shirt", multipart("image", "s.png", png)
        want, needle = 404, "shirt"
    elif case == "empty_file":
        raw, ctype = multipart("image", "empty.png", b"")
        want, needle = 422, "empty"
    else:
        raw, ctype = multipart("image", "cut.png", png[: len(png) // 3])
        want, needle = 422, "not a readable image"
    t0 = time.monotonic()
    st, out, ct = call(url, path, raw=raw, ctype=ctype)
    assert st == want and ct.startswith("application/json"), (st, out)
    assert needle.lower() in out["detail"].lower(), out
    if case == "bomb":
        assert time.monotonic() - t0 < 30  # refused from its header, nothing decoded (a loose bound)


def test_sketch_without_type_reads_it_from_the_sketch(service, png):
    url = service["url"]
    ready = call(url, "readyz")[1]
    assert ready["type_classifier"]["version"] == service["classifier"]["registered"]["version"]
    assert ready["type_classifier"]["classes"] == ["kimono", "skirt"] and ready["type_classifier"]["alias"] == "production"
    body, ctype = multipart("image", "skirt.png", png)
    st, a, _ = call(url, "v1/sketch", raw=body, ctype=ctype)
    assert st == 200, a
    p = a["type_probabilities"]
    assert a["type"] == "skirt" and a["type_inferred"] is True and set(p) == {"kimono", "skirt"}
    assert abs(sum(p.values()) - 1) < 1e-6 and p["skirt"] > 0.5, p
    # the type given: as before, and the same design as the inferred one
    st, b, _ = call(url, "v1/sketch?type=skirt", raw=body, ctype=ctype)
    assert st == 200 and b["type_inferred"] is False and "type_probabilities" not in b
    assert b["params"] == a["params"] and b["mesh"] == a["mesh"]
    body, ctype = multipart("image", "kimono.png", sketch_png("kimono"))
    st, k, _ = call(url, "v1/sketch", raw=body, ctype=ctype)
    assert st == 200 and k["type"] == "kimono" and k["type_probabilities"]["kimono"] > 0.5, k
    check_mesh(k["mesh"])
    # a blank page: one line, as with a type
    st, out, _ = call(url, "v1/sketch", raw=multipart("image", "blank.png", blank_png())[0], ctype=ctype)
    assert st == 422 and "no strokes" in out["detail"] and "\n" not in out["detail"], out


# ---------------------------------------------------------------- interpolate, retarget, pattern


def test_interpolation_runs_between_the_two_designs(service):
    from garment_ops.learn.model import GarmentModel

    url = service["url"]
    a = {"params": {"length": 0.25, "flare": 1.2}, "betas": MEAN}
    b = {"params": {"length": 0.48, "flare": 2.2}, "betas": [1.0] + [0.0] * 9}
    st, out, _ = call(url, "v1/interpolate", {"type": "skirt", "a": a, "b": b, "steps": 5})
    assert st == 200, out
    steps = out["steps"]
    assert [s["t"] for s in steps] == [0.0, 0.25, 0.5, 0.75, 1.0]
    model = GarmentModel.load(service["dirs"]["skirt"])
    g, mat, bb, _ = model._coerce(a["params"], None, np.array(a["betas"]))
    za = model.encode_params(g, mat, bb)
    first = np.asarray(steps[0]["mesh"]["vertices"])
    p0 = model.decode(za)[0]
    np.testing.assert_allclose(first, model.resolve_contact(p0.verts, np.clip(p0.betas, -1, 1))[0], atol=2e-5)  # t = 0: a's code
    lows = [np.asarray(s["mesh"]["vertices"])[:, 2].min() for s in steps]
    assert lows[0] < lows[-1] - 0.02 or lows[0] > lows[-1] + 0.02  # the hem moves between the two
    d = [np.abs(np.asarray(steps[i + 1]["mesh"]["vertices"]) - np.asarray(steps[i]["mesh"]["vertices"])).mean()
         for i in range(4)]
    assert max(d) < 3 * min(d) + 1e-4  # a path through the latent space, not a jump
    for bad, needle in (({"type": "skirt", "a": a, "b": b, "steps": 1}, "steps"),
                        ({"type": "skirt", "a": a, "b": {"params": {"flare": 99}}}, "flare"),
                        ({"type": "skirt", "a": a}, "b")):
        st, out, _ = call(url, "v1/interpolate", bad)
        assert st == 422 and needle in out["detail"], out


def test_retargeting_keeps_the_style_better_than_the_naive_design(service):
    from garment_ops.body import make_body, measure
    from garment_ops.patterns import make_sample

    url = service["url"]
    types = call(url, "v1/types")[1]["types"]["skirt"]["params"]
    targets = [[0.9, 0.4, 0, 0, 0, 0, 0, 0, 0, 0], [-0.9, -0.6, 0.3, 0, 0, 0, 0, 0, 0, 0]]
    design = {"type": "skirt", "params": {"length": 0.42, "flare": 2.0}, "betas": MEAN, "targets": targets}
    st, out, _ = call(url, "v1/retarget", design, timeout=300)
    assert st == 200, out
    assert len(out["results"]) == 2
    for r, b in zip(out["results"], targets):
        assert r["betas"] == b
        for s in types:
            assert s["low"] - 1e-9 <= r["params"][s["name"]] <= s["high"] + 1e-9
        assert r["sewable"] is True
        make_sample("skirt", r["params"], measure(make_body(np.array(b))), r["material"], "coarse")  # sews
        assert r["style_distance"] <= r["naive_style_distance"] + 1e-9
        check_mesh(r["mesh"])
        check_mesh(r["naive_mesh"])
    assert sum(r["style_distance"] < r["naive_style_distance"] for r in out["results"]) >= 1
    for bad, needle in (({**design, "targets": []}, "targets"), ({**design, "targets": [[0.0] * 10] * 9}, "targets"),
                        ({**design, "targets": [[0.0] * 3]}, "10"), ({**design, "targets": [[7.0] * 10]}, "range")):
        st, o, _ = call(url, "v1/retarget", bad)
        assert st == 422 and needle in o["detail"], o


def test_sewing_pattern_as_svg_and_dxf(service):
    url = service["url"]
    design = {"type": "kimono", "betas": [0.5] + [0.0] * 9}
    st, out, _ = call(url, "v1/pattern", design)
    assert st == 200, out
    root = ET.fromstring(out["svg"].encode())
    assert root.tag.endswith("svg") and len(list(root.iter())) > 5
    assert "SECTION" in out["dxf"] and "ENTITIES" in out["dxf"] and "EOF" in out["dxf"]
    st, svg, ct = call(url, "v1/pattern?format=svg", design)
    assert st == 200 and ct.startswith("image/svg+xml") and svg.startswith(b"<?xml")
    st, dxf, ct = call(url, "v1/pattern?format=dxf", design)
    assert st == 200 and b"ENTITIES" in dxf
    st, out, _ = call(url, "v1/pattern", {"type": "kimono", "params": {"sleeve_length": -3}})
    assert st == 422 and "sleeve_length" in out["detail"]


def test_the_ui_page_is_served(service):
    st, html, ct = call(service["url"], "")
    assert st == 200 and ct.startswith("text/html")
    if not (REPO / "dashboards" / "web" / "dist" / "index.html").exists():
        assert b"not built" in html
    else:
        assert b"<script" in html


# ---------------------------------------------------------------- simulation hand-off


def test_simulation_hand_off_runs_newton_in_the_background(service):
    url = service["url"]
    design = {"type": "skirt", "params": {"length": 0.3}, "betas": MEAN}
    st, job, _ = call(url, "v1/simulate", design)
    assert st == 202 and job["status"] in ("queued", "running"), job
    # the service answers while the simulation runs
    assert call(url, "v1/drape", design)[0] == 200
    t0 = time.monotonic()
    while True:
        st, s, _ = call(url, f"v1/simulate/{job['id']}")
        assert st == 200 and s["status"] in ("queued", "running", "done", "failed"), s
        if s["status"] in ("done", "failed") or time.monotonic() - t0 > 480:
            break
        time.sleep(2)
    assert s["status"] == "done", s
    v = check_mesh(s["mesh"])
    pred = np.asarray(call(url, "v1/drape", design)[1]["mesh"]["vertices"])
    assert v.shape == pred.shape  # the same template topology as the model's mesh
    q = s["quality"]
    assert q["status"] == "ok" and "quality" in q
    assert s["design"]["params"]["length"] == 0.3
    st, glb, _ = call(url, f"v1/simulate/{job['id']}?format=glb")
    assert st == 200 and glb[:4] == b"glTF"
    assert call(url, "v1/simulate/0123456789abcdef")[0] == 404
    assert call(url, "v1/simulate/..%2F..%2Fetc")[0] == 404
    st, out, _ = call(url, "v1/simulate", {"type": "skirt", "params": {"gather": 50}})
    assert st == 422 and "gather" in out["detail"]


# ---------------------------------------------------------------- model swap


def test_moving_the_alias_swaps_the_model_without_dropping_a_request(service, tmp_path):
    from workflows.retrain import set_production

    url, uri = service["url"], service["uri"]
    old = service["versions"]["skirt"]
    d2 = train_small(service["store"], "skirt", tmp_path / "skirt2", epochs=20, seed=7)
    new = register_models(uri, {"skirt": d2})["skirt"]
    design = {"type": "skirt", "params": {"length": 0.4}, "betas": MEAN}
    before = call(url, "v1/drape", design)[1]
    assert before["model_version"] == old
    results, others, stop = [], [], threading.Event()
    pair = {"type": "skirt", "a": {"params": {"length": 0.3}}, "b": {"params": {"length": 0.45}}, "steps": 4}

    def client(k: int):  # drapes, and interpolations beside them: the swap under mixed load
        while not stop.is_set():
            st, out, _ = call(url, "v1/drape", design, timeout=60)
            results.append((st, out.get("model_version") if isinstance(out, dict) else None))
            if k == 0:
                others.append(call(url, "v1/interpolate", pair, timeout=60)[0])

    threads = [threading.Thread(target=client, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    try:
        time.sleep(2)
        set_production(uri, "skirt", new, "swap test")
        t0 = time.monotonic()
        while call(url, "readyz")[1]["models"]["skirt"]["version"] != new:  # the periodic check (3 s here)
            assert time.monotonic() - t0 < 60, "the service did not pick up the moved alias"
            time.sleep(0.5)
        time.sleep(2)
    finally:
        stop.set()
        for t in threads:
            t.join(60)
    assert len(results) > 10
    assert all(st == 200 for st, _ in results), [r for r in results if r[0] != 200][:5]
    assert others and all(st == 200 for st in others), others
    versions = [v for _, v in results]
    assert versions[0] == old and versions[-1] == new and set(versions) == {old, new}
    after = call(url, "v1/drape", design)[1]
    assert after["mesh"] != before["mesh"]
    # the admin call swaps at once (rollback), and readiness says which versions are loaded
    set_production(uri, "skirt", old, "rollback after the swap test")
    st, out, _ = call(url, "v1/admin/reload", {})
    assert st == 200 and out["models"]["skirt"] == old
    assert call(url, "v1/drape", design)[1]["mesh"] == before["mesh"]


# ---------------------------------------------------------------- the command


def test_garment_serve_errors_are_one_line(tmp_path, serve_registry):
    import socket

    env_py = [sys.executable, "-m", "garment_ops.cli", "serve"]
    r = subprocess.run(env_py + ["--mlflow-uri", f"sqlite:///{tmp_path / 'missing.db'}", "--port", str(free_port())],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and "no MLflow store at" in r.stderr and not (tmp_path / "missing.db").exists()
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    r = subprocess.run(env_py + ["--mlflow-uri", serve_registry["uri"], "--alias", "nosuch", "--port", str(free_port())],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and "no registered garment model has the alias 'nosuch'" in r.stderr, r.stderr
    r = subprocess.run(env_py + ["--mlflow-uri", "sqlite:///relative.db"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "relative" in r.stderr
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run(env_py + ["--mlflow-uri", serve_registry["uri"], "--port", str(port)],
                           capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in r.stderr
    r = subprocess.run(env_py + ["--model", str(tmp_path / "nothing")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no model in" in r.stderr


def test_an_untyped_sketch_without_a_classifier_or_with_one_of_another_framing_is_one_line(serve_registry, png,
                                                                                            tmp_path):
    """In process (the app on the service object, no Ray): a model folder without a
    classifier, then with one that learned from fit-framed sketches."""
    import shutil

    import torch
    from starlette.testclient import TestClient

    from garment_ops.learn.classify import TypeClassifier
    from garment_ops.sketch.identity import LEGACY_IDENTITY
    from workflows.serve.app import make_app
    from workflows.serve.config import ServeConfig
    from workflows.serve.service import DesignService
    from workflows.type_classifier import ARTIFACT

    models = tmp_path / "models"
    shutil.copytree(serve_registry["dirs"]["skirt"], models / "skirt")
    threads = torch.get_num_threads()
    svc = DesignService(ServeConfig(model_dir=str(models), reload_interval_s=0))
    try:
        client = TestClient(make_app(svc))
        body, ctype = multipart("image", "skirt.png", png)
        post = lambda path: client.post(path, content=body, headers={"Content-Type": ctype})  # noqa: E731
        r = post("/v1/sketch")
        assert r.status_code == 422 and svc.ready()["type_classifier"] is None
        detail = r.json()["detail"]
        assert "no type classifier is loaded" in detail and "?type=skirt" in detail and "\n" not in detail
        assert post("/v1/sketch?type=skirt").status_code == 200
        clf = TypeClassifier.load(serve_registry["classifier"]["model_dir"])
        clf.identity = {**LEGACY_IDENTITY, "framing": {"rule": "fit", "fill": 0.85, "size": 224}}
        clf.save(models / ARTIFACT)
        svc.models.reload()
        assert svc.ready()["type_classifier"]["source"] == str(models / ARTIFACT)
        r = post("/v1/sketch")
        detail = r.json()["detail"]
        assert r.status_code == 422 and "fit framing" in detail and "body framing" in detail and "\n" not in detail
    finally:
        svc.close()
        if svc._blas is not None:
            svc._blas.restore_original_limits()
        torch.set_num_threads(threads)
