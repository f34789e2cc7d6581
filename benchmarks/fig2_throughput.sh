#!/bin/bash
# Figure 2's measurements in one GPU call: the physics ceiling of the scenes
# (`repro bench-env`) and training throughput on both backends (`repro bench`: MJX on the
# GPU against native MuJoCo stepped on the host; PPO 3 cubes, CRL 8 cubes), one process at
# a time, with the networks and batches of $SCALE (gpu: the paper's). Run from the
# repository root; results come back under $OUT (default ./gpu_out).
#   SCALE=smoke BATCH=64 ENV_CUBES=1,2 PPO_CUBES=1 CRL_CUBES=2 TIME_FACTOR=8 \
#     bash benchmarks/fig2_throughput.sh                                      # the CPU rehearsal
# Size knobs (the only things a rehearsal changes): SCALE, BATCH, DECISIONS, the scenes
# (ENV_CUBES for the physics ceiling, default 3,4,8; PPO_CUBES, default 3; CRL_CUBES,
# default 8: the paper's Figure 2) and TIME_FACTOR (multiplies every time limit: a CPU
# compiles slower than the GPU machine).
. "$(dirname "$0")/gpu_prologue.sh"
E="python3 -m repro bench-env --decisions ${DECISIONS:-50} --controls pd --append --out $OUT/env_sps_gpu.csv"
timeout $((100 * ${TIME_FACTOR:-1})) $E --cubes ${ENV_CUBES:-3,4,8} --batch ${BATCH:-2048,16384} || status=1
T="python3 -m repro bench --append --scale $SCALE --out $OUT/sps_gpu.csv"
timeout $((60 * ${TIME_FACTOR:-1})) $T --agents ppo --cubes ${PPO_CUBES:-3} --backends mjx || status=1
timeout $((45 * ${TIME_FACTOR:-1})) $T --agents ppo --cubes ${PPO_CUBES:-3} --backends host --unroll 40 || status=1
timeout $((80 * ${TIME_FACTOR:-1})) $T --agents crl --cubes ${CRL_CUBES:-8} --backends mjx || status=1
timeout $((45 * ${TIME_FACTOR:-1})) $T --agents crl --cubes ${CRL_CUBES:-8} --backends host || status=1
ls -la $OUT
exit ${status:-0}
