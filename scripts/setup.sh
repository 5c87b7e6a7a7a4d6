#!/usr/bin/env bash
# Creates .venv in the repository root and installs everything, the embedded model runtime included.
# llama-cpp-python is built from source without native/AMX code: a default build segfaults at the first
# decode on these CPUs (see README, "Embedded model"). pip caches the built wheel, so a rerun is quick.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
export LITELLM_LOCAL_MODEL_COST_MAP=True
.venv/bin/python -m pip install --quiet --upgrade pip
export CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AVX=ON -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON -DGGML_BMI2=ON"
export FORCE_CMAKE=1
.venv/bin/python -m pip install --quiet "llama-cpp-python==0.3.36"
.venv/bin/python -m pip install --quiet -e ".[test]"
# The run viewer's browser test drives a real headless Chromium from Debian's packages (no browser is
# downloaded at test time). Only as root, only where apt-get exists, only when it is missing.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } \
    || echo "setup: could not install chromium; the viewer's browser test will be skipped" >&2
fi
echo "setup: .venv ready ($(.venv/bin/python --version))"
