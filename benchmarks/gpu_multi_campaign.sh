#!/bin/bash
# One call of a campaign spread over every GPU of the machine, resumable across back-to-back
# calls on the same warm machine (its /tmp survives between them): `repro campaign` with
# one job (a vmapped seed group) per GPU slot, pinned by CUDA_VISIBLE_DEVICES, and
# --resume-dir, so a job longer than the call stops itself checkpointed at the budget's end
# and the next call resumes it. The results tree, the checkpoints and the job logs live in
# $STATE, under /tmp; each call packs the runs it finished into $OUT/campaign.tar.gz
# (metrics.csv, run.json, campaign.json; policies while they fit, as gpu_campaign.sh) and
# the job logs into $OUT/logs/jobs.tar.gz: 3 files back, under the 8 of 16 MiB a call returns.
# Exit 0: nothing left; 3: jobs left to resume (make the next call at once, the machine stays
# warm 30 s); 1: a job failed. Back here, after each call:
# `python -m repro import <files_at>/campaign.tar.gz`, then, once all are in,
# `snakemake --cores 2 --config scale=$SCALE train=false`.
#   FIGURES      comma-separated, in priority order (default fig6); or EXPERIMENTS (a list)
#   BUDGET_MIN   minutes after which jobs stop, checkpointed (default 8)
#   GRACE_S      seconds past the budget before a job still running is killed (default 45)
#   SEEDS        seeds per experiment (default: the scale's); GROUP: seeds per job (default all)
#   SLOTS        jobs sharing one GPU (default 1)
#   GPUS         CUDA_VISIBLE_DEVICES of the GPUs to use (default: every one nvidia-smi -L lists;
#                on a CPU, GPUS=0,1 makes two slots, each a CPU process: the rehearsal)
#   STATE        what is kept between calls (default /tmp/repro_multi)
#   SCALE=smoke GPUS=0,1 FIGURES=cpu_controls SEEDS=2 BUDGET_MIN=0.5 GRACE_S=900 \
#     bash benchmarks/gpu_multi_campaign.sh   # the CPU rehearsal (tests/test_gpu_multi.py)
. "$(dirname "$0")/gpu_prologue.sh"
STATE=${STATE:-/tmp/repro_multi}
mkdir -p $STATE/results/$SCALE $STATE/jobs
# The committed runs and calibration of the scale (gpu_snapshot.sh carries them), never over
# what an earlier call of this machine wrote.
[ ! -d results/$SCALE ] || cp -rn results/$SCALE/. $STATE/results/$SCALE/
[ -z "$GPUS" ] || export CUDA_VISIBLE_DEVICES=$GPUS
nvidia-smi -L 2>/dev/null || echo "no nvidia-smi; CUDA_VISIBLE_DEVICES=${CUDA_VISIBLE_DEVICES-unset}"
if [ -n "$EXPERIMENTS" ]; then what="--experiments $EXPERIMENTS"; else what="--figures ${FIGURES:-fig6}"; fi
python3 -m repro campaign --scale $SCALE $what --budget-minutes ${BUDGET_MIN:-8} \
  --slots-per-gpu ${SLOTS:-1} ${SEEDS:+--seeds $SEEDS} ${GROUP:+--group-size $GROUP} \
  --resume-dir $STATE/jobs --grace-s ${GRACE_S:-45} --root $STATE/results \
  --archive $OUT/campaign.tar.gz 2>&1 | tee $OUT/logs/campaign.log
status=${PIPESTATUS[0]}
[ ! -d $STATE/jobs/$SCALE/logs ] || tar -czf $OUT/logs/jobs.tar.gz -C $STATE/jobs/$SCALE logs
du -sh $STATE/jobs 2>/dev/null
ls -la $OUT $OUT/logs
exit $status
