#!/bin/bash
# Fetch, on a machine with PyPI, the wheels that a GPU machine without network lacks (its image
# has Python 3.12 with torch, numpy, PyYAML, tqdm, tensorboard, scipy, but not Sacred, PettingZoo,
# pymunk, pygame or Gymnasium), into .whl/ (git-ignored). bench/gpu_check.sh installs them there.
#   bash bench/gpu_wheels.sh
set -euo pipefail
cd "$(dirname "$0")/.."
grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >> .git/info/exclude
platforms=()
for p in manylinux_2_28_x86_64 manylinux_2_27_x86_64 manylinux_2_17_x86_64 manylinux2014_x86_64 manylinux1_x86_64; do
  platforms+=(--platform "$p")
done
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp "${platforms[@]}" \
  -d .whl sacred==0.8.7 docopt-ng==0.9.0 jsonpickle==4.1.4 munch==4.0.0 py-cpuinfo==9.0.0 GitPython==3.2.1 \
  gitdb==4.0.12 smmap==5.0.3 pettingzoo==1.28.0 gymnasium==1.4.0 farama-notifications==0.0.6 pymunk==7.4.0 \
  cffi==2.1.1 pycparser==3.12 pygame-ce==2.5.8
du -sh .whl
