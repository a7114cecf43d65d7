"""The main job (README's first command) on a tiny setting."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_demo_writes_every_garment(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run(
        [sys.executable, "-m", "garment_ops.cli", "demo", "--out", str(out), "--seed", "3", "--resolution", "coarse", "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    payload = json.loads(r.stdout)
    assert set(payload["garments"]) == {"shirt", "skirt", "kimono"}
    assert (out / "overview.png").stat().st_size > 10_000
    assert (out / "body.obj").stat().st_size > 0
    body = json.loads((out / "body.json").read_text())
    for name in ("shirt", "skirt", "kimono"):
        spec = json.loads((out / name / "pattern.json").read_text())
        assert spec["garment_type"] == name
        assert spec["body_betas"] == body["betas"]  # every garment sized on the same body
        for f in ("pattern.svg", "pattern.dxf", "panels.obj", "preview.png"):
            assert (out / name / f).stat().st_size > 0
