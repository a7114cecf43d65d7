#!/usr/bin/env bash
# Set up a fresh machine: a virtual environment in .venv with the project and its extras,
# Debian's Chromium for the browser tests, and the designers' web UI built with npm.
# torch is not needed by the core; when an extra needs it, the pinned CPU build is used.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[all]"

# The UI tests drive Debian's Chromium (Playwright's own browser download is not reachable).
if [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing Debian's chromium for the browser tests"
    apt-get install -y -q chromium chromium-driver >/dev/null 2>&1 \
      || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium chromium-driver >/dev/null; }
  else
    echo "note: /usr/bin/chromium is missing (apt-get install chromium chromium-driver); the UI tests will be skipped" >&2
  fi
fi

# The web UI (three.js and our code, bundled into dashboards/web/dist, served by `garment serve`).
if [ -f dashboards/web/package.json ]; then
  if command -v npm >/dev/null; then
    (cd dashboards/web && npm ci --no-audit --no-fund --loglevel=error && npm run --silent build)
  else
    echo "note: npm is missing; the web UI is not built (the API still serves)" >&2
  fi
fi
echo "environment ready: $(pwd)/.venv"
