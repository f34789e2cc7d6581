#!/bin/bash
# The tree a GPU call runs: `git archive HEAD` into .snap/ (ignored; carry it), the wheels
# of .whl/ beside it, and .snap/COMMIT naming the commit, so run.json and every CSV row
# name the code that ran even though the working tree (where others may be editing) is
# what travels. On the GPU machine:
#   cd .snap && export REPRO_GIT_COMMIT=$(cat COMMIT) REPRO_GIT_DIRTY=0 && bash benchmarks/<script>.sh
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf .snap && mkdir .snap
# results/ and tests/ stay behind: the call's results come back under $OUT, and the working
# tree travels too, so a copy of them would only push the call past its 64 MiB.
git archive HEAD -- . ':!results' ':!tests' | tar -x -C .snap
# But the committed runs of the scale the call trains (SCALE, default gpu; metrics.csv and
# run.json, no policies: 90 KB for gpu) and the campaign's calibration: a campaign judges
# "missing" against results/ and sizes its jobs from the calibration there, so without them
# a call would retrain what is committed.
kept=$(git ls-tree -r --name-only HEAD -- "results/${SCALE:-gpu}/runs" "results/${SCALE:-gpu}/campaign_calibration.json" \
  | grep -v '/policy\.msgpack$' || true)
[ -z "$kept" ] || git archive HEAD -- $kept | tar -x -C .snap
git rev-parse HEAD > .snap/COMMIT
# The wheels but MuJoCo's viewer and its GL bindings (mujoco-studio, pyopengl, glfw: 12 MB
# that `import mujoco, mujoco.mjx` does not need, its renderers being optional imports), so
# that the tree and the snapshot fit the 64 MiB a GPU call carries.
# WHEELS=0 leaves them out: a later call on the same warm machine finds them installed
# in /tmp/site (gpu_prologue.sh), and the room goes to what it carries beside (a part of
# the warp-lang wheel, benchmarks/warp_transport.sh).
if [ -d .whl ] && [ "${WHEELS:-1}" != 0 ]; then
  mkdir .snap/.whl
  for w in .whl/*.whl; do
    case $(basename $w) in mujoco_studio-*|pyopengl-*|glfw-*) ;; *) cp $w .snap/.whl/;; esac
  done
fi
du -sh .snap
