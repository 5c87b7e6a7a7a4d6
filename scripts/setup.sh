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
echo "setup: .venv ready ($(.venv/bin/python --version))"
