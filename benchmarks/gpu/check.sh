#!/usr/bin/env bash
# The GPU check (issue 33): MuJoCo Warp env throughput at 1024 / 4096 / 8192 worlds and PPO training
# throughput with the paper's networks (algo=ppo_paper) on one GPU, in one run, printed. Meant for a lent
# GPU machine that reaches no package index (it has Python 3.12 with CUDA PyTorch); on any machine with
# the project installed it runs as well (no .whl/: nothing is installed).
#
#   here:   bash benchmarks/gpu/fetch_wheels.sh          # .whl/p1 .. .whl/p4, 56 MiB each at most
#   there:  one call per piece, carrying .whl/p<k> (a warm machine keeps the earlier ones), the last:
#           bash benchmarks/gpu/check.sh                  # about 8 minutes, most of it compiling kernels
#
# Budget (GPU_CHECK_* to change): data and retargeting of 4 right-hand sequences, then
# benchmarks/env_throughput.py --backend warp (50 steps per world count, the first call compiling the
# kernels) and benchmarks/train_throughput.py algo=ppo_paper at 4096 worlds (4 iterations after a warm-up).
set -uo pipefail
cd "$(dirname "$0")/../.."
export PYTHONUNBUFFERED=1 MUJOCO_GL=${MUJOCO_GL:-egl} TACTISKILL_CACHE=${TACTISKILL_CACHE:-/tmp/tactiskill-cache}
WORLDS=${GPU_CHECK_WORLDS:-1024 4096 8192}
TRAIN_WORLDS=${GPU_CHECK_TRAIN_WORLDS:-4096}
DEVICE=${GPU_CHECK_DEVICE:-cuda:0}
PY=${PYTHON:-python3}
t0=$(date +%s)
if ls .whl/p*/wheels.tar.* >/dev/null 2>&1; then
  rm -rf /tmp/gpu-wheels && mkdir -p /tmp/gpu-wheels
  cat $(ls .whl/p*/wheels.tar.* | sort -t. -k4 -n) | tar -x -C /tmp/gpu-wheels || { echo "error: the wheel pieces do not join (carry every .whl/p<k>)"; exit 1; }
  $PY -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/gpu-site /tmp/gpu-wheels/*.whl || exit 1
  export PYTHONPATH=/tmp/gpu-site:$PWD${PYTHONPATH:+:$PYTHONPATH}
else
  export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}
fi
$PY - <<'PYEOF' || exit 1
import torch, warp, mujoco, mujoco_warp, torchrl
gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no CUDA device"
print(f"torch {torch.__version__} ({gpu}), warp {warp.__version__}, mujoco {mujoco.__version__}, torchrl {torchrl.__version__}")
PYEOF
echo "== set-up $(( $(date +%s) - t0 )) s"
echo "== env throughput: MuJoCo Warp on $DEVICE, single hand (full pipeline vs mujoco_warp.step alone)"
timeout "${GPU_CHECK_ENV_S:-300}" $PY benchmarks/env_throughput.py --backend warp --device "$DEVICE" --robot inspire \
  --worlds $WORLDS --steps 50 --repeats 1 || echo "env throughput: failed or timed out (rc $?)"
echo "== $(( $(date +%s) - t0 )) s: training throughput, algo=ppo_paper, $TRAIN_WORLDS worlds on $DEVICE"
timeout "${GPU_CHECK_TRAIN_S:-200}" $PY benchmarks/train_throughput.py --robot inspire --worlds "$TRAIN_WORLDS" \
  --iterations 4 --no-profile algo=ppo_paper device="$DEVICE" env.backend=warp env.warp_device="$DEVICE" \
  dataset.max_sequences=4 dataset.split=null \
  || echo "training throughput: failed or timed out (rc $?)"
echo "== done in $(( $(date +%s) - t0 )) s"
