#!/bin/bash
# The GPU machine's one prepared check (issue 19), after benchmarks/device_prepare.sh here:
#   run(command="true", carry=[".wpa"]); run(command="true", carry=[".wpb"])   (the warp-lang wheel's parts)
#   run(command="bash benchmarks/device_run.sh learner", carry=[".whl", ".data", ".wpc"], timeout_s=420)
#   run(command="bash benchmarks/device_run.sh warp", timeout_s=400)     (files stay on the warm machine)
# Installs the carried wheels, runs the CPU/GPU parity test, then the trainer's throughput with the
# learner on the CPU and on the GPU at the recipe's sizes and at the paper's (one process, 16 cores), then
# MuJoCo Warp: its parity test on CUDA and its worlds/s over 1k-16k worlds against BatchSim on 16 cores.
# Everything it prints and writes lands in $OUT (device_*.md: RESULTS sections to paste).
set -uo pipefail
what=${1:-all}  # learner | warp | all
wheels=(.whl/*.whl)
if [ -f .wpa/part00 ] && [ -f .wpb/part01 ] && [ -f .wpc/part02 ]; then
  mkdir -p /tmp/wp && cat .wpa/part00 .wpb/part01 .wpc/part02 > "/tmp/wp/$(cat .wpc/name)" && wheels+=(/tmp/wp/*.whl)
else
  echo "warp-lang parts missing (.wpa .wpb .wpc): the MuJoCo Warp checks will be skipped"
fi
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "${wheels[@]}" || exit
export PYTHONPATH=/tmp/site:$PWD/src:$PWD/benchmarks AMPKIT_DATA=$PWD/.data PYTHONUNBUFFERED=1 MUJOCO_GL=egl
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
{ nvidia-smi -L; lscpu | grep "Model name"; nproc; python3 -c "import torch, mujoco; print(torch.__version__, mujoco.__version__)"; } | tee "$OUT/device_machine.txt"
if [[ $what == all || $what == learner ]]; then
  timeout 90 python3 -m pytest -q -p no:cacheprovider tests/integration/test_device.py 2>&1 | tee "$OUT/device_test.log"
  timeout 300 python3 benchmarks/trainer_speed.py --iterations 6 --variants recipe cuda paper-size paper-size+cuda \
      --out "$OUT/device_trainer_speed.md" 2>&1 | tail -20
fi
if [[ $what == all || $what == warp ]]; then
  timeout 150 python3 -m pytest -q -p no:cacheprovider tests/integration/test_warp_sim.py 2>&1 | tee "$OUT/device_warp_test.log" | tail -5
  timeout 220 python3 benchmarks/warp_throughput.py --device cuda --worlds 1024 2048 4096 8192 16384 --cpu-baseline \
      --out "$OUT/device_warp_throughput.md" 2>&1 | tail -12
fi
