#!/bin/bash
# One GPU call, in stages (default: all, in this order; name some to run only those):
#   controls    positive controls on the authors' task: PPO and StableCRL, 3 cubes PD-5
#               ($CONTROLS), vmapped seeds $CONTROL_SEEDS (default 0-2) each, side by
#               side, at $SCALE, into
#               $OUT/results/$SCALE/runs
#   throughput  the throughput table of benchmarks/gpu_throughput.py (4-cube PD-5 CRL and
#               PPO: alone, 3 vmapped seeds, 3 processes, physics ceiling, breakdown)
# Results under $OUT (default ./gpu_out); runs packed in $OUT/runs.tgz with the logs (in
# parts of $PART_SIZE, runs.tgz.part.*, when it is bigger).
#   SCALE=smoke CUBES=1 SEEDS=2 CONTROLS="ppo_1c_pd5 stablecrl_1c_pd5" \
#     bash benchmarks/gpu_first_call.sh                             # the CPU rehearsal
# Size knobs (the only things a rehearsal changes): SCALE, CONTROLS (the control
# experiments, default "ppo_3c_pd5 stablecrl_3c_pd5"), CUBES (throughput scene),
# CONTROL_SEEDS, PART_SIZE, REPEATS, SEEDS (of the throughput's vmap and procs modes), and the time limits
# CONTROL_S, THROUGHPUT_S, WORKER_S.
. "$(dirname "$0")/gpu_prologue.sh"
STAGES=${*:-controls throughput}
for stage in $STAGES; do
  case $stage in controls|throughput) ;; *) echo "unknown stage $stage: allowed controls, throughput" >&2; exit 2;; esac
done
[ $SCALE = smoke ] && TINY=--tiny || TINY=
for stage in $STAGES; do case $stage in
controls)
  for e in ${CONTROLS:=ppo_3c_pd5 stablecrl_3c_pd5}; do
    XLA_PYTHON_CLIENT_PREALLOCATE=false timeout ${CONTROL_S:-330} python3 -m repro train --experiment $e \
      --seeds ${CONTROL_SEEDS:-0-2} --scale $SCALE --out-root $RUNS > $OUT/logs/$e.log 2>&1 &
  done
  wait
  for e in $CONTROLS; do tail -n 5 $OUT/logs/$e.log; done
  python3 -m repro.runs.done_rule $RUNS/*/* | tee $OUT/logs/controls_state.txt
  tar czf $OUT/runs.tgz -C $OUT results logs
  # A file that comes back from a GPU call holds at most 16 MiB, and one 4 x 1024 CRL policy
  # is 26 MB: a bigger archive is split into parts of $PART_SIZE (default 15M); join them
  # with `cat runs.tgz.part.* > runs.tgz` (its sha256 is in the log).
  if [ $(stat -c %s $OUT/runs.tgz) -gt $(numfmt --from=iec ${PART_SIZE:=15M}) ]; then
    sha256sum $OUT/runs.tgz && split -b $PART_SIZE $OUT/runs.tgz $OUT/runs.tgz.part. && rm $OUT/runs.tgz
  fi
  # A seed group that ran out of time leaves nothing (seed groups do not checkpoint): say so.
  grep -v ": complete" $OUT/logs/controls_state.txt && { echo "CONTROLS INCOMPLETE (limit CONTROL_S=${CONTROL_S:-330} s)"; status=1; } ;;
throughput)
  # Exit status 1: a worker failed (the others' rows are written); 124: the limit cut it short.
  timeout ${THROUGHPUT_S:-330} python3 benchmarks/gpu_throughput.py $TINY --agents crl,ppo --seeds ${SEEDS:-3} \
    --num-cubes ${CUBES:-4} --repeats ${REPEATS:-2} --timeout ${WORKER_S:-120} --out $OUT/gpu_throughput.csv > $OUT/logs/throughput.log 2>&1 \
    || { echo "THROUGHPUT INCOMPLETE (exit $?, limit THROUGHPUT_S=${THROUGHPUT_S:-330} s)"; status=1; }
  tail -n 40 $OUT/logs/throughput.log ;;
esac; done
ls -la $OUT
exit ${status:-0}
