#!/usr/bin/env bash
# Data-parallel training is exact: `mpirun -np 2 sirvdb train --batch B` gives the same
# model and checkpoint, byte for byte, as one process with --batch B (the ranks sum their
# crops' gradients in crop order), also across a checkpoint and --resume; and a batch
# that the ranks cannot share is refused.
# usage: mpi_train_test.sh SIRVDB MPIEXEC MESH
set -u
sirvdb=$1 mpiexec=$2 mesh=$3
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
# OpenMPI refuses root unless told; CI runs as root
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
# OpenMPI's own allocations at start-up are not ours to report under the sanitizers
[ -z "${SIRVDB_SANITIZED:-}" ] || export ASAN_OPTIONS=detect_leaks=0
mkdir -p "$dir/data" && cp "$mesh" "$dir/data/"
fails=0
ok() { echo "ok: $1"; }
bad() { echo "FAIL: $1"; fails=$((fails + 1)); }
one=("$sirvdb") two=("$mpiexec" -np 2 "$sirvdb")
train() { # RANKS OUT STEPS [options]: --batch 4 at K = 64 from the same seed, on one or two ranks
  local -n run=$1
  local out=$2 steps=$3; shift 3
  "${run[@]}" train --data "$dir/data" --lambda 0.01 --out "$out" --steps "$steps" --res 64 --val none \
    --cache "$dir/cache" --batch 4 --seed 3 "$@" >"$out.log" 2>&1
}
mkdir -p "$dir/one" "$dir/two"
train one "$dir/one/m.snc" 3 || bad "one process: $(cat "$dir/one/m.snc.log")"
train two "$dir/two/m.snc" 3 || bad "mpirun -np 2: $(cat "$dir/two/m.snc.log")"
if cmp -s "$dir/one/m.snc" "$dir/two/m.snc" && cmp -s "$dir/one/m.snc.ckpt" "$dir/two/m.snc.ckpt"; then
  ok "2 ranks x 2 crops = 1 rank x 4 crops after 3 steps (model and checkpoint identical)"
else
  bad "2 ranks and 1 rank differ after 3 steps"
fi
# a step with one crop per step is not the same run: the comparison above can fail
train one "$dir/one/b1.snc" 3 --batch 1
if ! cmp -s "$dir/one/m.snc" "$dir/one/b1.snc"; then ok "--batch 1 gives another model"; else bad "--batch had no effect"; fi
# across a checkpoint: 2 steps, then --resume to 4, on 2 ranks and on 1
for r in one two; do
  train $r "$dir/$r/res.snc" 2 && train $r "$dir/$r/res.snc" 4 --resume || bad "$r: resume: $(cat "$dir/$r/res.snc.log")"
done
if cmp -s "$dir/one/res.snc.ckpt" "$dir/two/res.snc.ckpt" && grep -q "^batch 4$" "$dir/two/res.snc.ckpt.data"; then
  ok "2 steps + --resume to 4: 2 ranks = 1 rank"
else
  bad "resume under mpirun differs"
fi
if ! train two "$dir/two/odd.snc" 1 --batch 3 &&
   grep -q "need a multiple of 2 crops per step" "$dir/two/odd.snc.log"; then ok "--batch 3 on 2 ranks refused"
else bad "--batch 3 on 2 ranks: $(cat "$dir/two/odd.snc.log")"; fi
[ $fails = 0 ]
