#!/bin/bash
# Issue 42's CPU runs, one PPO process at a time under nice -n 19 (two CRL runs share the 2
# cores): the KL anatomy of cpu ppo_1c_pd5 seed 2 (the authors' order and unclipped input,
# each change alone, both), PD-1 seed 1 under the authors' settings, the cpu arm
# ppo_2c_pd1 rerun with today's defaults (3 seeds), then the cpu3 sweep (3 cubes PD-5,
# 2.56M decisions, seed 0) in order of what it tells. Every run is a `repro train` folder
# (run.json: commit, config, overrides, device) under results/bench/.
#   bash benchmarks/ppo_issue42_queue.sh [stage...]   stages: anatomy pd1 rerun rerun_all cap sweep_x2 sweep sweep_best
# ONLY="name ..." trains only the folders of those names (two workers split a stage that way).
set -u
cd "$(dirname "$0")/.."
. .venv/bin/activate
LOG=${LOG:-/tmp/ppo42}; mkdir -p "$LOG"
B=results/bench
AUTHORS="--set loss_normalizer=updated --set input_clip=none"
train() {  # out experiment scale seed sets...
  local out=$1 exp=$2 scale=$3 seed=$4; shift 4
  if [ -n "${ONLY:-}" ] && [[ " $ONLY " != *" $(basename "$out") "* ]]; then return; fi
  if python -m repro.runs.done_rule "$out" >/dev/null 2>&1; then echo "done: $out"; return; fi
  echo "$(date -u +%H:%M:%S) start $out $*"
  nice -n 19 python -m repro train --experiment "$exp" --seed "$seed" --scale "$scale" \
      --out "$out" --checkpoint-every 1 --quiet "$@" > "$LOG/$(echo "$out" | tr / _).log" 2>&1
  echo "$(date -u +%H:%M:%S) end $out rc $?"
}
stages=${*:-anatomy pd1 rerun rerun_all cap sweep}
for stage in $stages; do case $stage in
anatomy)
  A=$B/ppo_kl_anatomy
  train $A/authors_seed2 ppo_1c_pd5 cpu 2 $AUTHORS
  train $A/rollout_only_seed2 ppo_1c_pd5 cpu 2 --set loss_normalizer=rollout --set input_clip=none
  train $A/clip_only_seed2 ppo_1c_pd5 cpu 2 --set loss_normalizer=updated --set input_clip=10
  train $A/defaults_seed2 ppo_1c_pd5 cpu 2 ;;
pd1)
  train $B/ppo_kl_anatomy/pd1_authors_seed1 ppo_2c_pd1 cpu 1 $AUTHORS ;;
rerun)
  for s in 1 0 2; do train $B/ppo_cpu_rerun/ppo_2c_pd1/seed$s ppo_2c_pd1 cpu $s; done ;;
rerun_all)  # the other committed cpu PPO arms, with today's defaults (these reruns are now
            # results/cpu/runs/ppo_*; the runs they replaced are results/bench/ppo_cpu_before42)
  for e in ppo_2c_raw ppo_2c_pd5 ppo_1c_pd5; do
    for s in 0 1 2; do train $B/ppo_cpu_rerun/$e/seed$s $e cpu $s; done
  done ;;
cap)  # issue 31's cpu batch (64 x 40, 4 x 8: 1,280 steps in 102,400 decisions), which collapsed
  for s in ${CAP_SEEDS:-0 1 2}; do
    train $B/ppo_cap_check/e64_u40_m4_x8_seed$s ppo_2c_pd5 cpu $s --set num_envs=64 --set num_epochs=8
  done ;;
sweep_x2)  # the sweep's second configuration alone
  train $B/ppo_cpu3_sweep/e1280_u40_m4_x2 ppo_3c_pd5 cpu3 0 --set num_epochs=2 ;;
sweep)
  S=$B/ppo_cpu3_sweep
  train $S/e1280_u40_m4_x8 ppo_3c_pd5 cpu3 0 --set num_epochs=8
  train $S/e1280_u40_m4_x2 ppo_3c_pd5 cpu3 0 --set num_epochs=2
  train $S/e1280_u40_m4_x1 ppo_3c_pd5 cpu3 0
  train $S/e1280_u40_m4_x1_lr3e-4 ppo_3c_pd5 cpu3 0 --set learning_rate=3e-4
  train $S/e1280_u40_m4_x4 ppo_3c_pd5 cpu3 0 --set num_epochs=4
  train $S/e256_u40_m4_x1 ppo_3c_pd5 cpu3 0 --set num_envs=256
  train $S/e640_u80_m8_x1 ppo_3c_pd5 cpu3 0 --set num_envs=640 --set unroll_length=80 --set num_minibatches=8
  train $S/e1280_u40_m4_x1_authors ppo_3c_pd5 cpu3 0 $AUTHORS ;;
sweep_best)  # the sweep's best on seed 0, on seeds 1-4 (the committed folders ran at 4f42b34,
             # where 2 epochs was the cpu3 scale's own setting, so their run.json lists no --set)
  for s in 1 2 3 4; do train $B/ppo_cpu3_sweep/e1280_u40_m4_x2_seed$s ppo_3c_pd5 cpu3 $s --set num_epochs=2; done ;;
*) echo "unknown stage $stage" >&2; exit 2;;
esac; done
