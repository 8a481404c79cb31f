#!/usr/bin/env bash
# The test-range scores of every shipped agent (results/test-range/README.md), one command at a
# time, from the repository root: `bash results/test-range/run.sh`. Every command draws from
# ris_uav_env.seeds.TEST (seeds 1000000-1000099), which no training or selection has read.
# `bash results/test-range/run.sh FROM` starts at the FROM-th step (1-based): a rerun of the rest.
# The records name the commands before the generic ones (variants-agent, generalist); these are
# their generic forms (docs/cli.md), which results/refactor/compare_results.py checks give the same numbers.
set -u
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
P=agents/pretrained
OUT=results/test-range
PY=${PYTHON:-python}
FROM=${1:-1}
N=0
step() {
  N=$((N + 1))
  if [ "$N" -lt "$FROM" ]; then return; fi
  echo "== $(date -u +%FT%TZ) step $N: $*"
  nice "$PY" -m agents.cli "$@" || echo "!! failed: $*"
}

step evaluate --model $P/ppo-RisUav-v0.zip --name PPO --model $P/sac-RisUav-v0.zip --name SAC --episodes 100 \
  --json $OUT/paper/evaluation.json --plot $OUT/paper/trajectories.png --no-progress
step evaluate --model $P/ppo-RisUav-v0-bits1.zip --name 'PPO by DAgger (1-bit)' \
  --model $P/ppo-RisUav-v0.zip --name 'PPO continuous, not fine-tuned' --env RisUav-v0 --env-kwargs phase_bits=1 \
  --episodes 100 --json $OUT/variants/agent-bits1.json --no-progress
step evaluate --model $P/ppo-RisUav-v0-bits2.zip --name 'PPO by DAgger (2-bit)' \
  --model $P/ppo-RisUav-v0.zip --name 'PPO continuous, not fine-tuned' --env RisUav-v0 --env-kwargs phase_bits=2 \
  --episodes 100 --json $OUT/variants/agent-bits2.json --no-progress
for T in 200 740; do
  step evaluate --model $P/ppo-RisUavMultiUser-v0-T$T.zip --name 'PPO (DAgger)' \
    --model $P/sac-RisUavMultiUser-v0-T$T.zip --name 'SAC (DAgger)' --episodes 100 --jobs 1 \
    --json $OUT/multiuser/agents-T$T.json --plot $OUT/multiuser/trajectories-T$T.png --plot-draws 1 --no-progress
done
step evaluate --model $P/ppo-RisUav-v0-csi0.1.zip --name 'PPO fine-tuned (CSI 0.1)' \
  --model $P/ppo-RisUav-v0.zip --name 'PPO continuous, not fine-tuned' --env RisUav-v0 --env-kwargs csi_error=0.1 \
  --episodes 100 --json $OUT/variants/agent-csi0.1.json --no-progress
step evaluate --model $P/ppo-RisUavRandom-v0.zip --episodes 100 --paper-draws 0 --jobs 1 \
  --json $OUT/generalist/evaluation.json --no-progress
echo "== $(date -u +%FT%TZ) done"
