#!/bin/bash
# One campaign call: train the named figures' missing runs (not complete under the
# committed results/$SCALE/runs) as vmapped seed groups that fit the budget, one job at a
# time on the card unless SLOTS says otherwise, and pack them into $OUT/campaign.tar.gz (runs,
# campaign.json, the calibration).
# Back here: `python -m repro import <files_at>/campaign.tar.gz`, commit, rebuild with
# `snakemake --cores 2 --config scale=$SCALE train=false`.
#   FIGURES   comma-separated, in priority order (default fig6)
#   BUDGET_MIN  minutes of training (default 8; keep the call inside its 10 minutes)
#   SLOTS     jobs sharing the card (default 1: side by side in call 2, PPO and StableCRL
#             each ran 2.3-2.5x slower than alone, and a job's estimate is of it alone); SEEDS: seeds per
#             experiment (default: the scale's)
#   SCALE=smoke FIGURES=cpu_controls BUDGET_MIN=6 SEEDS=1 SLOTS=1 bash benchmarks/gpu_campaign.sh   # the CPU rehearsal
. "$(dirname "$0")/gpu_prologue.sh"
python3 -m repro campaign --scale $SCALE --figures ${FIGURES:-fig6} --budget-minutes ${BUDGET_MIN:-8} \
  --slots-per-gpu ${SLOTS:-1} ${SEEDS:+--seeds $SEEDS} --archive $OUT/campaign.tar.gz 2>&1 | tee $OUT/logs/campaign.log
status=${PIPESTATUS[0]}
ls -la $OUT
exit $status
