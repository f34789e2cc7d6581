#!/bin/bash
# Carries the warp-lang wheel (149 MB; a GPU call carries 64 MiB, the working tree included)
# to a GPU machine in parts over back-to-back calls, and joins and installs it there.
# A warm machine keeps /tmp between calls (for 30 s after each), while the repository copy's
# ignored folders are laid anew; so each call carries one part and moves it to $PARTS_DIR.
#
#   bash benchmarks/warp_transport.sh split                 # here: .whl/warp/parts/ + manifest
#   # device calls, back to back (carry .whl/warp/parts/partNN and .whl/warp/parts/MANIFEST):
#   bash benchmarks/warp_transport.sh receive               # each call: part -> $PARTS_DIR
#   bash benchmarks/warp_transport.sh join                  # the call that runs Warp
#   export PYTHONPATH=$SITE${PYTHONPATH:+:$PYTHONPATH}      # then import warp
#
# split downloads the wheel with pip (the version mujoco-mjx's `warp` extra names, WARP_PIN)
# into .whl/warp/ (git-ignored) unless it is there, and cuts it into parts of PART_MB
# (default: what a call has room for beside the tracked tree, at most 60 MB). MANIFEST lists
# the wheel's name and sha256 and each part's sha256; `receive` and `join` check them, and
# `join` refuses a wheel whose sha256 is not the manifest's, so a part lost to a cold
# machine (a fresh /tmp) or cut short is named, never installed. `status` lists what the
# machine holds. Knobs: WARP_PIN, PART_MB, PARTS_DIR (/tmp/warp_parts), SITE (/tmp/site),
# WHEEL_DIR (.whl/warp), PIP_PLATFORM (manylinux_2_28_x86_64), PY (3.12).
set -euo pipefail
cd "$(dirname "$0")/.."
WARP_PIN=${WARP_PIN:-warp-lang==1.18.0}
WHEEL_DIR=${WHEEL_DIR:-.whl/warp}
PARTS_DIR=${PARTS_DIR:-/tmp/warp_parts}
SITE=${SITE:-/tmp/site}
CARRY_MIB=64
sha() { sha256sum "$1" | cut -d' ' -f1; }

case ${1:-} in
split)
  mkdir -p "$WHEEL_DIR"
  wheel=$(ls "$WHEEL_DIR"/warp_lang-*.whl 2>/dev/null | head -1 || true)
  if [ -z "$wheel" ]; then
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version "${PY:-3.12}" \
      --platform "${PIP_PLATFORM:-manylinux_2_28_x86_64}" "$WARP_PIN" -d "$WHEEL_DIR"
    wheel=$(ls "$WHEEL_DIR"/warp_lang-*.whl | head -1)
  fi
  if [ -z "${PART_MB:-}" ]; then
    # Room a call has: 64 MiB less the tracked files and the untracked, unignored ones
    # (what travels with every call), less 2 MiB for the manifest and growth.
    tree=$( { git ls-files -z; git ls-files -z --others --exclude-standard; } | du -cb --files0-from=- 2>/dev/null | tail -1 | cut -f1)
    PART_MB=$(( (CARRY_MIB * 1048576 - tree - 2 * 1048576) / 1000000 ))
    [ $PART_MB -le 60 ] || PART_MB=60
    [ $PART_MB -ge 1 ] || { echo "no room for a part: the tree is $tree bytes" >&2; exit 2; }
  fi
  rm -rf "$WHEEL_DIR/parts" && mkdir -p "$WHEEL_DIR/parts"
  split -b "${PART_MB}000000" -d -a 2 "$wheel" "$WHEEL_DIR/parts/part"
  {
    echo "wheel $(basename "$wheel") $(sha "$wheel") $(stat -c %s "$wheel")"
    for p in "$WHEEL_DIR"/parts/part*; do echo "part $(basename "$p") $(sha "$p")"; done
  } > "$WHEEL_DIR/parts/MANIFEST"
  n=$(ls "$WHEEL_DIR"/parts/part* | wc -l)
  echo "split $(basename "$wheel") into $n parts of <= ${PART_MB} MB: carry .whl/warp/parts/MANIFEST and one part a call:"
  for p in "$WHEEL_DIR"/parts/part*; do echo "  $p"; done
  ;;
receive)
  mkdir -p "$PARTS_DIR"
  [ -f "$WHEEL_DIR/parts/MANIFEST" ] && cp "$WHEEL_DIR/parts/MANIFEST" "$PARTS_DIR/MANIFEST"
  got=0
  for p in "$WHEEL_DIR"/parts/part*; do
    [ -f "$p" ] || continue
    want=$(awk -v n="$(basename "$p")" '$1 == "part" && $2 == n {print $3}' "$PARTS_DIR/MANIFEST")
    [ "$(sha "$p")" = "$want" ] || { echo "$(basename "$p"): sha256 is not the manifest's" >&2; exit 1; }
    cp "$p" "$PARTS_DIR/" && got=$((got + 1))
  done
  echo "received $got part(s)"
  exec bash "$0" status
  ;;
status)
  [ -f "$PARTS_DIR/MANIFEST" ] || { echo "no manifest in $PARTS_DIR (a fresh machine: start again from part00)"; exit 0; }
  have=0; missing=""
  while read -r kind name hash _; do
    [ "$kind" = part ] || continue
    if [ -f "$PARTS_DIR/$name" ] && [ "$(sha "$PARTS_DIR/$name")" = "$hash" ]; then have=$((have + 1)); else missing="$missing $name"; fi
  done < "$PARTS_DIR/MANIFEST"
  echo "parts on this machine: $have of $(grep -c '^part ' "$PARTS_DIR/MANIFEST"); missing:${missing:- none}"
  ;;
join)
  [ -f "$PARTS_DIR/MANIFEST" ] || { echo "no manifest in $PARTS_DIR: carry the parts first" >&2; exit 1; }
  read -r _ name want size < <(grep '^wheel ' "$PARTS_DIR/MANIFEST")
  bash "$0" status
  cat $(awk '$1 == "part" {print "'"$PARTS_DIR"'/" $2}' "$PARTS_DIR/MANIFEST") > "$PARTS_DIR/$name"
  got=$(sha "$PARTS_DIR/$name")
  if [ "$got" != "$want" ] || [ "$(stat -c %s "$PARTS_DIR/$name")" != "$size" ]; then
    echo "$name: joined sha256 $got, the manifest's $want: not installed" >&2; rm -f "$PARTS_DIR/$name"; exit 1
  fi
  echo "$name: sha256 $got matches the manifest"
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target "$SITE" "$PARTS_DIR/$name"
  echo "installed into $SITE: export PYTHONPATH=$SITE\${PYTHONPATH:+:\$PYTHONPATH}"
  ;;
*)
  echo "usage: $0 split|receive|status|join" >&2; exit 2 ;;
esac
