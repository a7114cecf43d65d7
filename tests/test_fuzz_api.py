"""Fuzzing the designers' API from its own OpenAPI schema with schemathesis: a bounded
number of generated requests per operation against the real service; no response may be
a 5xx (every bad input is a 4xx that names the problem). POST /v1/simulate is left out:
each accepted case would queue a Newton simulation (test_serve covers it)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("schemathesis")

EXAMPLES = 12
"""Generated cases per operation and phase (about 600 requests in all)."""


def test_no_generated_request_gets_a_server_error(service, tmp_path):
    report = tmp_path / "fuzz.json"
    cmd = [str(Path(sys.executable).parent / "schemathesis"), "run", service["url"] + "openapi.json",
           "--checks", "not_a_server_error", "--max-examples", str(EXAMPLES), "--seed", "20261216",
           "--exclude-operation-id", "simulate_v1_simulate_post", "--workers", "1", "--request-timeout", "120",
           "--report", "ndjson", "--report-ndjson-path", str(report), "--warnings", "off"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1500, cwd=tmp_path)  # its .schemathesis/ cache there
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-6000:]
    cases = statuses = 0
    codes: dict[int, int] = {}
    for line in report.read_text().splitlines():
        ev = json.loads(line)
        for name, body in ev.items():
            if name.endswith("ScenarioFinished") and isinstance(body, dict):
                for rec in (body.get("recorder") or {}).get("interactions", {}).values():
                    resp = rec.get("response") or {}
                    if "status_code" in resp:
                        statuses += 1
                        codes[resp["status_code"]] = codes.get(resp["status_code"], 0) + 1
                cases += 1
    print(f"schemathesis: {cases} scenarios, {statuses} responses, by status {dict(sorted(codes.items()))}")
    assert statuses >= 200  # it really ran
    assert not [c for c in codes if c >= 500], codes
    assert codes.get(200, 0) >= 20  # and reached the models, not only the validators
