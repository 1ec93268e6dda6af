#!/usr/bin/env bash
# The training state committed in models/state/ resumes exactly: for every NAME.snc.ckpt
# there, `sirvdb train --check-resume` evaluates the next step of the run (its crop, rate
# row and weight) from a fresh copy and compares the loss with the one recorded when the
# state was saved. Bit-exact on the machine kind that saved it; another CPU's kernel build
# may differ in the last bits (accepted below 1e-5 relative, and said).
# usage: state_test.sh SIRVDB MODELS_STATE_DIR MESHES_DIR
set -u
sirvdb=$1 state=$2 meshes=$3
if [ ! -d "$meshes/train" ]; then echo "skip: no training meshes at $meshes/train"; exit 0; fi
shopt -s nullglob
ckpts=("$state"/*.snc.ckpt)
if [ ${#ckpts[@]} = 0 ]; then echo "FAIL: no committed training state in $state"; exit 1; fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fails=0
for c in "${ckpts[@]}"; do
  name=$(basename "$c" .snc.ckpt)
  cp "$c" "$dir/$name.snc.ckpt" && cp "$c.data" "$dir/$name.snc.ckpt.data"
  out=$("$sirvdb" train --check-resume --out "$dir/$name.snc" --data "$meshes/train" --cache "$dir/cache" --val none 2>&1)
  if echo "$out" | grep -q "bit-exact"; then
    echo "ok: $name: $(echo "$out" | grep -o 'at step [0-9]*.*')"
  elif rel=$(echo "$out" | grep -o 'differs by [0-9.e+-]*' | awk '{print $3}') && [ -n "$rel" ] &&
       awk -v r="$rel" 'BEGIN { exit !(r < 1e-5) }'; then
    echo "ok: $name: the next step's loss differs by $rel relative (another CPU's kernels)"
  else
    echo "FAIL: $name: $out"; fails=$((fails + 1))
  fi
done
[ $fails = 0 ]
