#!/bin/bash
# The Warp backend's GPU call (issue 41): join the carried warp-lang wheel
# (benchmarks/warp_transport.sh), the checks against MJX's JAX implementation
# (benchmarks/warp_checks.py), Warp's kernel cache measured and returned, and the throughput
# side by side: the physics ceiling (`repro bench-env`) and training decisions/s (`repro
# bench`) of mjx (JAX), mjx_warp and host (native MuJoCo), one process at a time. Run from a
# snapshot (benchmarks/gpu_snapshot.sh), after the wheel's parts were carried:
#   cd .snap && export REPRO_GIT_COMMIT=$(cat COMMIT) REPRO_GIT_DIRTY=0 SCALE=gpu
#   STAGES=join,checks,cache,physics bash benchmarks/warp_call.sh     # call A
#   STAGES=join,train bash benchmarks/warp_call.sh                     # call B
#   # the CPU rehearsal (tests/test_warp_rehearsal.py) runs the same with small knobs
# Knobs: STAGES (receive: a carried part of the wheel; join, checks, cache, physics,
# train, runs), SCALE, BATCH (physics worlds, default 2048,16384), DECISIONS (20), ENV_CUBES
# (3,4,8), PPO_CUBES (3; empty: none), CRL_CUBES (4,8; empty: none), BACKENDS (mjx,mjx_warp;
# host in train: native MuJoCo), CHECK_ARGS (warp_checks.py's sizes), GOLDEN, POLICY,
# REPO_ROOT (the copy around the snapshot, ..), TIME_FACTOR (an integer: every time limit times this);
# the runs stage: RUN_EXPERIMENT, RUN_SEED, RUN_BACKEND, RUN_SETS, RUN_S (its seconds).
# A call that carries one part of the wheel can run other stages too (the JAX rows): the
# parts must come back to back, so each call does what fits in a minute or two.
. "$(dirname "$0")/gpu_prologue.sh"
STAGES=,${STAGES:-join,checks,cache,physics,train},
B=${BACKENDS:-mjx,mjx_warp}
TF=${TIME_FACTOR:-1}
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-/tmp/warp_cache}  # outlives the call on a warm machine
has() { case $STAGES in *,$1,*) return 0;; *) return 1;; esac; }
stamp() { echo "== $(date -u +%H:%M:%S) $*"; }
status=0
if has receive; then  # a part of the wheel carried at the repository copy's .whl/warp/parts
  stamp receive
  WHEEL_DIR=$(cd ${REPO_ROOT:-..} && pwd)/.whl/warp bash benchmarks/warp_transport.sh receive || status=1
fi
if has join; then
  stamp join
  if python3 -c "import warp" 2>/dev/null; then echo "warp already importable: $(python3 -c 'import warp; print(warp.config.version)')"
  else bash benchmarks/warp_transport.sh join || exit 1; fi
fi
[ -d /tmp/site ] && case ":${PYTHONPATH:-}:" in *:/tmp/site:*) ;; *) export PYTHONPATH=/tmp/site${PYTHONPATH:+:$PYTHONPATH};; esac
python3 -c "import warp, mujoco.mjx; print('warp', warp.config.version, 'kernel cache', warp.config.kernel_cache_dir)" 2>&1 | grep -v "^Warp\|^   " || true
ROOT=${REPO_ROOT:-..}  # the repository copy around .snap (tests/ and the policies stay out of a snapshot)
if has checks; then
  stamp checks
  timeout $((360 * TF)) python3 benchmarks/warp_checks.py --out $OUT/warp_checks.csv \
    --golden ${GOLDEN:-$ROOT/tests/data/golden_reference.npz} \
    --policy ${POLICY:-$ROOT/results/gpu/runs/ppo_3c_pd5/seed0} ${CHECK_ARGS:-} 2>&1 | grep -v "^Module " || status=1
  [ ${PIPESTATUS[0]} = 0 ] || status=1
fi
if has cache; then
  # Warp's kernel cache: how large it is, whether it comes back (<= 16 MiB a returned file),
  # and what a process costs with it restored from that archive against a cold one.
  stamp cache
  du -sh $WARP_CACHE_PATH 2>/dev/null
  tar -czf $OUT/warp_kernel_cache.tgz -C $(dirname $WARP_CACHE_PATH) $(basename $WARP_CACHE_PATH) && ls -la $OUT/warp_kernel_cache.tgz
  probe="import time; t=time.time(); import jax; from repro.bench import throughput as b; r=b.bench_env_row(${ENV_CUBES_FIRST:-3}, 'pd', 64, 5, b.stacking.SolverOptions(), 'mjx_warp'); print('first call (compile) s', r['compile_s'], 'process s', round(time.time()-t, 1))"
  # The cold compile is the checks' first Warp program (their log); here the cache is put
  # away, restored from the archive that comes back, and a fresh process timed with it.
  mv $WARP_CACHE_PATH $WARP_CACHE_PATH.kept && mkdir -p $(dirname $WARP_CACHE_PATH) && tar -xzf $OUT/warp_kernel_cache.tgz -C $(dirname $WARP_CACHE_PATH)
  echo "cache restored from the returned archive:"; REPRO_JAX_CACHE=/tmp/jaxcache_probe timeout $((200 * TF)) python3 -c "$probe" 2>&1 | grep -v "^Module \|^Warp\|^   "
  rm -rf $WARP_CACHE_PATH && mv $WARP_CACHE_PATH.kept $WARP_CACHE_PATH
  [ $(stat -c %s $OUT/warp_kernel_cache.tgz) -le 16000000 ] || { echo "kernel cache archive over 16 MB: left here"; mv $OUT/warp_kernel_cache.tgz /tmp/; }
fi
if has physics; then
  stamp physics
  timeout $((240 * TF)) python3 -m repro bench-env --decisions ${DECISIONS:-20} --controls pd --append \
    --out $OUT/env_sps_warp.csv --cubes ${ENV_CUBES:-3,4,8} --batch ${BATCH:-2048,16384} --backends ${B//,host/} 2>&1 | grep -v "^Module " || status=1
fi
if has train; then
  # Training decisions/s of each backend of BACKENDS (PPO at PPO_CUBES, CRL at CRL_CUBES);
  # host: native MuJoCo's rows (PPO with a 40-step unroll, as fig2_throughput.sh).
  stamp train
  T="python3 -m repro bench --append --scale $SCALE --out $OUT/sps_warp.csv"
  for b in ${B//,/ }; do
    if [ $b = host ]; then
      [ -z "${PPO_CUBES-3}" ] || timeout $((60 * TF)) $T --agents ppo --cubes ${PPO_CUBES-3} --backends host --unroll 40 2>&1 || status=1
      [ -z "${CRL_CUBES-4,8}" ] || timeout $((120 * TF)) $T --agents crl --cubes ${CRL_CUBES-4,8} --backends host 2>&1 || status=1
    else
      [ -z "${PPO_CUBES-3}" ] || timeout $((90 * TF)) $T --agents ppo --cubes ${PPO_CUBES-3} --backends $b 2>&1 | grep -v "^Module " || status=1
      [ -z "${CRL_CUBES-4,8}" ] || timeout $((150 * TF)) $T --agents crl --cubes ${CRL_CUBES-4,8} --backends $b 2>&1 | grep -v "^Module " || status=1
    fi
  done
fi
if has runs; then
  # A full `repro train` under Warp (issue 41's item 6: what one call trains): RUN_EXPERIMENT
  # seed RUN_SEED at the scale with RUN_SETS (e.g. a longer budget), backend RUN_BACKEND,
  # checkpointed at every evaluation and stopped (exit 3) before RUN_S seconds are up; its
  # folder ($OUT/warp_train_<run>/, the run.json naming backend and commit: one folder down,
  # within the two a call returns, its rows staged in .staging/ when stopped) comes back.
  stamp runs
  R=$OUT/warp_train_${RUN_EXPERIMENT:-crl_4c_pd5_r12}_seed${RUN_SEED:-0}_${RUN_BACKEND:-mjx_warp}
  timeout $(( (${RUN_S:-480} + 60) * TF)) python3 -m repro train --experiment ${RUN_EXPERIMENT:-crl_4c_pd5_r12} \
    --seed ${RUN_SEED:-0} --scale $SCALE --set backend=${RUN_BACKEND:-mjx_warp} ${RUN_SETS:-} --out $R \
    --checkpoint-every 1 --stop-at $(( $(date +%s) + ${RUN_S:-480} * TF )) 2>&1 | grep -v "^Module \|^Warp\|^   "
  rc=${PIPESTATUS[0]}; echo "repro train exit $rc (3: stopped at --stop-at, checkpointed)"
  [ $rc = 0 ] || [ $rc = 3 ] || status=1
  rm -f $R/checkpoint.ckpt  # (its state would not come back: over the 16 MiB a returned file may have)
fi
stamp done
ls -la $OUT
exit $status
