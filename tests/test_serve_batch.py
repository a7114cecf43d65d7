"""Sketch queries batched across requests: the networks run once for the sketches that
arrive together (``@serve.batch`` in the Serve ingress, ``DesignService.infer_sketches``
under it), and each caller still gets its own answer, the one it gets alone."""

import io
import json
import threading

import numpy as np
import pytest

pytest.importorskip("ray")
pytest.importorskip("fastapi")
pytest.importorskip("torch")

from test_serve import call, multipart  # noqa: E402


def drawings(store: str, n: int) -> list[tuple[str, bytes]]:
    """n distinct uploads: (type, PNG) of the store's skirts and kimonos drawn at 480 px."""
    from PIL import Image

    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.patterns.sample import template
    from garment_ops.sketch import SketchConfig, render_sketch
    from garment_ops.sketch.io import to_uint8

    out = []
    for t, k in (("skirt", n - n // 3), ("kimono", n // 3)):
        idx = index_store(store, t)
        s = read_samples(store, t, idx.part("all")[:k], sketches=False)
        faces = np.asarray(template(t, idx.attrs.get("resolution", "coarse")).faces)
        for v in s.verts:
            buf = io.BytesIO()
            Image.fromarray(to_uint8(render_sketch(v, faces, SketchConfig(size=480)))).save(buf, format="PNG")
            out.append((t, buf.getvalue()))
    return out


def same_answer(a: dict, b: dict) -> None:
    """One answer computed alone and in a batch: equal but for float32 rounding (a batch
    of n runs other matrix kernels than a batch of 1)."""
    assert a["type"] == b["type"] and a["sketch_png_base64"] == b["sketch_png_base64"]
    for part in ("params", "material"):
        assert a[part].keys() == b[part].keys()
        for k in a[part]:
            assert b[part][k] == pytest.approx(a[part][k], rel=1e-5, abs=1e-6), (part, k)
    assert np.allclose(a["betas"], b["betas"], rtol=1e-5, atol=1e-5)
    va, vb = np.asarray(a["mesh"]["vertices"]), np.asarray(b["mesh"]["vertices"])
    assert va.shape == vb.shape and np.abs(va - vb).max() <= 3e-5  # metres; the payload rounds to 1e-5


def test_concurrent_sketches_each_get_their_own_answer_and_a_bad_one_fails_alone(service):
    url = service["url"]
    ups = drawings(service["store"], 9)

    def post(t: str, png: bytes):
        body, ctype = multipart("image", "s.png", png)
        return call(url, f"v1/sketch?type={t}", raw=body, ctype=ctype)

    alone = []
    for t, png in ups:
        st, a, _ = post(t, png)
        assert st == 200, a
        alone.append(a)
    assert len({json.dumps(a["params"], sort_keys=True) for a in alone}) == len(ups)  # distinct answers
    blank = io.BytesIO()
    from PIL import Image

    Image.new("RGB", (480, 480), "white").save(blank, format="PNG")
    batched = 0
    for _round in range(3):  # until the replica has answered several in one pass (the first round, as a rule)
        before = call(url, "readyz")[1]["sketch_batches"]
        got: list = [None] * (len(ups) + 1)

        def go(i: int):
            got[i] = post(*ups[i]) if i < len(ups) else post("skirt", blank.getvalue())

        threads = [threading.Thread(target=go, args=(i,)) for i in range(len(got))]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        for a, (st, b, _) in zip(alone, got):
            assert st == 200, b
            same_answer(a, b)
        st, bad, _ = got[-1]
        assert st == 422 and "no strokes" in bad["detail"]  # the blank page fails alone
        after = call(url, "readyz")[1]["sketch_batches"]
        batched = (after["sketches"] - before["sketches"]) - (after["passes"] - before["passes"])
        if batched > 0:
            break
    assert batched > 0 and after["largest"] > 1, after  # the networks did run for several sketches at once


def test_a_sketch_that_breaks_the_shared_pass_fails_only_its_own_caller(serve_registry):
    """In process, the batched stage itself: a NaN sketch (its HOG raises) and one of the
    wrong size (the stack raises) in a pass with good ones of two types."""
    from garment_ops.errors import GarmentError
    from workflows.serve.config import ServeConfig
    from workflows.serve.service import DesignService, SketchJob

    svc = DesignService(ServeConfig(mlflow_uri=serve_registry["uri"], reload_interval_s=0))
    try:
        from garment_ops.sketch.io import open_image_bytes

        ups = drawings(serve_registry["store"], 3)
        jobs = [svc.prepare_sketch(t, open_image_bytes(png)) for t, png in ups]
        alone = [svc.infer_sketches([j])[0] for j in jobs]
        m = jobs[0].m
        nan = SketchJob("skirt", m, np.full_like(jobs[0].sketch, np.nan), "canvas", None)
        small = SketchJob("skirt", m, jobs[0].sketch[:100, :100], "canvas", None)
        out = svc.infer_sketches([jobs[0], nan, jobs[1], small, jobs[2]])
        assert isinstance(out[1], GarmentError) and "NaN" in str(out[1])
        assert isinstance(out[3], GarmentError) and "224x224" in str(out[3])
        for a, b in zip(alone, (out[0], out[2], out[4])):
            assert not isinstance(b, Exception)
            assert a.params.keys() == b.params.keys()
            assert np.allclose(list(a.params.values()), list(b.params.values()), rtol=1e-5, atol=1e-6)
            assert np.abs(a.verts - b.verts).max() < 1e-5
        assert jobs[0].t == "skirt" and jobs[2].t == "kimono"  # two models in one pass: grouped
    finally:
        svc.close()
