#!/bin/bash
# The device checks in one go, for a machine with a CUDA GPU: the wheels of bench/gpu_wheels.sh
# (if .whl/ exists) into /tmp/site, decomarl from src/, then tests/test_device.py (on a GPU its
# CUDA test compares one update of every method with the CPU's) and bench/devices.py. Without a
# GPU it runs the same on the CPU (the CUDA rows and test are skipped).
#   bash bench/gpu_check.sh            (PYTHON=... to pick the interpreter; default python3)
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ -d .whl ]; then
  "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site .whl/*.whl || exit 1
fi
mkdir -p /tmp/decomarl_pkg && ln -sfn "$PWD/src" /tmp/decomarl_pkg/decomarl
export PYTHONPATH="/tmp/site:/tmp/decomarl_pkg${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1 MUJOCO_GL=egl SDL_VIDEODRIVER=dummy
"$PY" -c "import torch; print('torch', torch.__version__, '| GPU:', torch.cuda.get_device_name(0) if torch.cuda.is_available() else 'none')"
"$PY" -m pytest -q -p no:cacheprovider tests/test_device.py || status=1
"$PY" bench/devices.py --reps "${REPS:-10}" || status=1
exit "${status:-0}"
