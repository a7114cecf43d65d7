#!/usr/bin/env bash
# Set up a fresh machine: a virtual environment in .venv with the project and its extras.
# torch is not needed by the core; when an extra needs it, the pinned CPU build is used.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[all]"
echo "environment ready: $(pwd)/.venv"
