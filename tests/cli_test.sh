#!/usr/bin/env bash
# End-to-end checks of the sirvdb command line: a round trip through the real OpenVDB
# tools, and bad input rejected with one error line, a non-zero exit and no output file.
# usage: cli_test.sh SIRVDB EXAMPLE_MESH
set -u
sirvdb=$1
ref=$2
source "$(dirname "$0")/cli_lib.sh"

# --- help for every command ---
for c in mesh2vdb vdb2mesh compress decompress eval info model devices train; do
  if "$sirvdb" $c --help | grep -q "usage: sirvdb $c"; then ok; else bad "$c --help"; fi
done
if "$sirvdb" --help | grep -q mesh2vdb; then ok; else bad "sirvdb --help"; fi
expect_error "unknown command" 2 "$dir/none" -- "$sirvdb" frobnicate
expect_error "help of an unknown command" 2 "$dir/none" -- "$sirvdb" help frobnicate

# --- the round trip, and the real OpenVDB tools on our output ---
if "$sirvdb" mesh2vdb "$ref" "$dir/h.vdb" --res 64 >"$dir/m2v.txt"; then ok; else bad "mesh2vdb"; fi
nvox=$(sed -n 's/.* -> \([0-9]*\) voxels.*/\1/p' "$dir/m2v.txt")
if "$sirvdb" vdb2mesh "$dir/h.vdb" "$dir/h.obj" >/dev/null && [ -s "$dir/h.obj" ]; then ok; else bad "vdb2mesh obj"; fi
if "$sirvdb" vdb2mesh "$dir/h.vdb" "$dir/h.ply" >/dev/null && [ -s "$dir/h.ply" ]; then ok; else bad "vdb2mesh ply"; fi
# our PLY reads back through OpenMesh
if "$sirvdb" mesh2vdb "$dir/h.ply" "$dir/h2.vdb" --res 64 >/dev/null; then ok; else bad "re-reading our PLY"; fi
if command -v vdb_print >/dev/null; then
  vdb_print -l "$dir/h.vdb" >"$dir/print.txt" 2>&1
  if grep -q "class: level set" "$dir/print.txt"; then ok; else bad "vdb_print: not a level set"; fi
  count=$(sed -n 's/.*file_voxel_count: *\([0-9]*\).*/\1/p' "$dir/print.txt")
  if [ -n "$nvox" ] && [ "$count" = "$nvox" ]; then ok; else bad "vdb_print counts '$count' voxels, we wrote '$nvox'"; fi
  if grep -q "sirvdb_res: 64" "$dir/print.txt"; then ok; else bad "vdb_print: no sirvdb_res metadata"; fi
else
  echo "skip: vdb_print not installed"
fi
if command -v vdb_tool >/dev/null; then
  if vdb_tool -quiet -read "$dir/h.vdb" -ls2mesh -write "$dir/vt.obj" && [ -s "$dir/vt.obj" ]; then ok; else bad "vdb_tool -ls2mesh on our file"; fi
  # a foreign level set (OpenVDB's own, band 3 voxels) goes through vdb2mesh
  vdb_tool -quiet -read "$ref" -mesh2ls voxel=0.02 -write "$dir/foreign.vdb"
  if "$sirvdb" vdb2mesh "$dir/foreign.vdb" "$dir/foreign.ply" >/dev/null && [ -s "$dir/foreign.ply" ]; then ok; else bad "vdb2mesh of vdb_tool's level set"; fi
  # compressed at its own voxel size and decoded onto its own index space
  if "$sirvdb" compress "$dir/foreign.vdb" "$dir/foreign.sirz" >"$dir/fc.txt" &&
     "$sirvdb" decompress "$dir/foreign.sirz" "$dir/foreign_d.vdb" >/dev/null; then ok; else bad "foreign .vdb round trip: $(cat "$dir/fc.txt")"; fi
  if command -v vdb_print >/dev/null; then
    vs_in=$(vdb_print -l "$dir/foreign.vdb" | sed -n 's/.*voxel size: //p')
    vs_out=$(vdb_print -l "$dir/foreign_d.vdb" | sed -n 's/.*voxel size: //p')
    if [ -n "$vs_in" ] && [ "$vs_in" = "$vs_out" ]; then ok; else bad "foreign voxel size '$vs_in' came back as '$vs_out'"; fi
    # the bounding boxes of active voxels agree to a voxel or two (same index space, not shifted)
    bb() { vdb_print -l "$1" | sed -n 's/.*Bounding box of active voxels: //p' | sed 's/->/ /' | tr -d '[],' ; }
    if paste <(bb "$dir/foreign.vdb" | tr ' ' '\n' | grep .) <(bb "$dir/foreign_d.vdb" | tr ' ' '\n' | grep .) |
       awk 'NF == 2 { d = $1 - $2; if (d < -2 || d > 2) bad = 1; n++ } END { exit bad || n != 6 }'; then ok
    else bad "foreign index bbox $(bb "$dir/foreign.vdb") came back as $(bb "$dir/foreign_d.vdb")"; fi
  fi
  vdb_tool -quiet -sphere r=1 dim=32 -ls2fog -write "$dir/fog.vdb"
  expect_error "fog volume" 1 "$dir/fog.obj" -- "$sirvdb" vdb2mesh "$dir/fog.vdb" "$dir/fog.obj"
else
  echo "skip: vdb_tool not installed"
fi

# --- eval: several TESTs against one reference give the figures of one call each ---
"$sirvdb" eval "$ref" "$dir/h.ply" --samples 3000 --json >"$dir/one.json"
"$sirvdb" eval "$ref" "$ref" "$dir/nofile.ply" "$dir/h.ply" --samples 3000 --json >"$dir/many.json" 2>"$dir/stderr"
rc=$?
g() { grep "\"$1\":" "$2" | sed 's/,$//'; }
if [ $rc = 1 ] && [ "$(grep -c '^{' "$dir/many.json")" = 3 ] && head -1 "$dir/many.json" | grep -q '^\[$' &&
   [ "$(g error "$dir/many.json" | grep -c nofile.ply)" = 1 ] && grep -q "nofile.ply" "$dir/stderr" &&
   g surface_chamfer_l1 "$dir/many.json" | head -1 | awk '{exit !($2 < 1e-12)}' &&
   [ -n "$(g surface_chamfer_l1 "$dir/one.json")" ] &&
   [ "$(g surface_chamfer_l1 "$dir/many.json" | tail -1)" = "$(g surface_chamfer_l1 "$dir/one.json")" ] &&
   [ "$(g chamfer_l1 "$dir/many.json" | tail -1)" = "$(g chamfer_l1 "$dir/one.json")" ]; then ok
else bad "eval with several TESTs (exit $rc): $(cat "$dir/many.json" "$dir/stderr")"; fi

# --- bad input ---
printf 'v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n' >"$dir/degenerate.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\n' >"$dir/nofaces.obj"
: >"$dir/empty.ply"
printf 'ply\nformat ascii 1.0\nelement vertex 3\n' >"$dir/truncated.ply"
# binary PLY with a NaN and one with an infinite coordinate
for v in nan inf; do
  bits='\x00\x00\xc0\x7f'
  [ $v = inf ] && bits='\x00\x00\x80\x7f'
  {
    printf 'ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n'
    printf "$bits"'\x00\x00\x00\x00\x00\x00\x00\x00'
    printf '\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00\x00\x00'
    printf '\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00'
    printf '\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00'
  } >"$dir/$v.ply"
done
echo "not a vdb" >"$dir/text.vdb"
o="$dir/out.vdb"
expect_error "missing file" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/missing.ply" "$o"
expect_error "unknown format" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/text.vdb.xyz" "$o"
expect_error "empty file" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/empty.ply" "$o"
expect_error "truncated ply" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/truncated.ply" "$o"
expect_error "no faces" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/nofaces.obj" "$o"
expect_error "degenerate mesh" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/degenerate.obj" "$o"
expect_error "NaN coordinate" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/nan.ply" "$o"
expect_error "infinite coordinate" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/inf.ply" "$o"
# OBJ: what OpenMesh would drop silently is an error naming the line
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -2147483648\n' >"$dir/idx_min.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4294967297\n' >"$dir/idx_big.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\nf 1 2 3\n' >"$dir/nan.obj"
expect_error "OBJ index -2^31" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/idx_min.obj" "$o"
expect_error "OBJ index 2^32+1" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/idx_big.obj" "$o"
expect_error "OBJ NaN vertex" 1 "$o" -- "$sirvdb" compress "$dir/nan.obj" "$dir/nan.sirz"
# OFF (the fuzzer's finds: OpenMesh's reader reserved 3-14 GB from each of these; ours reads OFF now)
printf 'OFF0 2 1ste|\n0 0 0\n' >"$dir/magic.off"
printf 'OFF 0 0 003\n' >"$dir/sameline.off"
printf 'OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2000000000000000000000 0 1 2\n' >"$dir/valence.off"
expect_error "OFF bad magic" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/magic.off" "$o"
expect_error "OFF without faces" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/sameline.off" "$o"
expect_error "OFF huge face" 1 "$o" -- "$sirvdb" mesh2vdb "$dir/valence.off" "$o"
expect_error "K too small" 2 "$o" -- "$sirvdb" mesh2vdb "$ref" "$o" --res 15
expect_error "K too large" 2 "$o" -- "$sirvdb" mesh2vdb "$ref" "$o" --res 2049
expect_error "K not a number" 2 "$o" -- "$sirvdb" mesh2vdb "$ref" "$o" --res 12x
expect_error "bad band" 2 "$o" -- "$sirvdb" mesh2vdb "$ref" "$o" --band -1
expect_error "bad sign" 2 "$o" -- "$sirvdb" mesh2vdb "$ref" "$o" --sign magic
expect_error "unknown option" 2 "$o" -- "$sirvdb" mesh2vdb "$ref" "$o" --frob
expect_error "output not .vdb" 2 "$dir/out.obj" -- "$sirvdb" mesh2vdb "$ref" "$dir/out.obj"
expect_error "output folder missing" 1 "$dir/no/such/dir/x.vdb" -- "$sirvdb" mesh2vdb "$ref" "$dir/no/such/dir/x.vdb"
expect_error "vdb2mesh missing file" 1 "$dir/x.obj" -- "$sirvdb" vdb2mesh "$dir/missing.vdb" "$dir/x.obj"
expect_error "vdb2mesh not a vdb" 1 "$dir/x.obj" -- "$sirvdb" vdb2mesh "$dir/text.vdb" "$dir/x.obj"
expect_error "vdb2mesh bad output" 2 "$dir/x.xyz" -- "$sirvdb" vdb2mesh "$dir/h.vdb" "$dir/x.xyz"

# --- model files and devices ---
m=$dir/r.snc
if "$sirvdb" model --init --seed 7 "$m" >"$dir/stdout" && grep -q "431779 parameters" "$dir/stdout"; then ok; else bad "model --init: $(cat "$dir/stdout")"; fi
if "$sirvdb" info "$m" | grep -q "SNC model"; then ok; else bad "info on a .snc"; fi
"$sirvdb" model --init --seed 7 "$dir/r2.snc" >/dev/null
if cmp -s "$m" "$dir/r2.snc"; then ok; else bad "model --init is not deterministic"; fi
head -c 1000 "$m" >"$dir/cut.snc"
expect_error "info truncated model" 1 "$dir/none" -- "$sirvdb" info "$dir/cut.snc"
expect_error "model without action" 2 "$dir/x.snc" -- "$sirvdb" model "$dir/x.snc"
if "$sirvdb" devices >"$dir/stdout" 2>&1 && grep -q " ok " "$dir/stdout"; then ok; else bad "devices: $(cat "$dir/stdout")"; fi
expect_error "devices bad option" 2 "$dir/none" -- "$sirvdb" devices --frob

# --- compress / decompress (built-in model, K=64 to stay quick) ---
z=$dir/h.sirz
if "$sirvdb" compress "$ref" "$z" --res 64 >"$dir/stdout" 2>&1 && grep -q "bits per input vertex" "$dir/stdout"; then ok; else bad "compress: $(cat "$dir/stdout")"; fi
if "$sirvdb" info "$z" | grep -q "K=64"; then ok; else bad "info on a .sirz"; fi
for out in d.vdb d.obj d.ply; do
  if "$sirvdb" decompress "$z" "$dir/$out" >"$dir/stdout" 2>&1 && [ -s "$dir/$out" ]; then ok; else bad "decompress to $out: $(cat "$dir/stdout")"; fi
done
if "$sirvdb" compress "$dir/h.vdb" "$dir/v.sirz" >/dev/null 2>&1 && "$sirvdb" info "$dir/v.sirz" | grep -q "K=64"; then ok; else bad "compress our .vdb keeps its K"; fi
if "$sirvdb" decompress "$z" "$dir/r.ply" --device ref >/dev/null && [ -s "$dir/r.ply" ]; then ok; else bad "decompress --device ref"; fi
head -c 100 "$z" >"$dir/cut.sirz"
expect_error "decompress truncated" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/cut.sirz" "$dir/x.ply"
cp "$z" "$dir/flip.sirz"; printf '\x55' | dd of="$dir/flip.sirz" bs=1 seek=200 conv=notrunc 2>/dev/null
expect_error "decompress corrupt" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/flip.sirz" "$dir/x.ply"
expect_error "decompress wrong model" 1 "$dir/x.ply" -- "$sirvdb" decompress "$z" "$dir/x.ply" --model "$m"
expect_error "decompress not sirz" 1 "$dir/x.ply" -- "$sirvdb" decompress "$ref" "$dir/x.ply"
expect_error "decompress bad output" 2 "$dir/x.xyz" -- "$sirvdb" decompress "$z" "$dir/x.xyz"
expect_error "compress bad output" 2 "$dir/x.vdb" -- "$sirvdb" compress "$ref" "$dir/x.vdb"
expect_error "compress missing input" 1 "$dir/x.sirz" -- "$sirvdb" compress "$dir/missing.ply" "$dir/x.sirz"
expect_error "compress bad device" 1 "$dir/x.sirz" -- "$sirvdb" compress "$ref" "$dir/x.sirz" --device nosuchdevice
# the error keeps the reason it wraps (it came out empty: the message was formatted into itself)
if grep -q 'no OpenCL device matches "nosuchdevice"' "$dir/stderr"; then ok; else bad "bad device: $(cat "$dir/stderr")"; fi
# - for stdin and stdout: the same bytes as through files, the summary on stderr, no temporary left
if cat "$ref" | "$sirvdb" compress - - --res 64 >"$dir/p.sirz" 2>"$dir/p.txt" && cmp -s "$dir/p.sirz" "$z" &&
   grep -q "stdin -> stdout" "$dir/p.txt"; then ok; else bad "compress - -: $(cat "$dir/p.txt")"; fi
if ! ls "${TMPDIR:-/tmp}" | grep -q "sirvdb-stdin-"; then ok; else bad "compress - left its temporary copy"; fi
if "$sirvdb" decompress - "$dir/p.ply" <"$z" >/dev/null && "$sirvdb" decompress "$z" "$dir/q.ply" >/dev/null &&
   cmp -s "$dir/p.ply" "$dir/q.ply"; then ok; else bad "decompress - OUT differs from decompress FILE OUT"; fi
expect_error "decompress garbage on stdin" 1 "$dir/x.ply" -- sh -c 'echo garbage | "$1" decompress - "$2"' sh "$sirvdb" "$dir/x.ply"
expect_error "compress unknown model name" 1 "$dir/x.sirz" -- "$sirvdb" compress "$ref" "$dir/x.sirz" --model nosuchmodel
expect_error "compress bad res" 2 "$dir/x.sirz" -- "$sirvdb" compress "$ref" "$dir/x.sirz" --res 5

# --- train: usage errors, and a tiny real run with a checkpoint and --resume ---
mkdir -p "$dir/tdata"
cp "$ref" "$dir/tdata/"
t=$dir/t.snc
expect_error "train bad lambda" 2 "$t" -- "$sirvdb" train --data "$dir/tdata" --lambda -1 --out "$t"
expect_error "train lambda not a number" 2 "$t" -- "$sirvdb" train --data "$dir/tdata" --lambda abc --out "$t"
expect_error "train without lambda" 2 "$t" -- "$sirvdb" train --data "$dir/tdata" --out "$t"
expect_error "train --data without a value" 2 "$t" -- "$sirvdb" train --lambda 0.01 --out "$t" --data
expect_error "train missing data folder" 2 "$t" -- "$sirvdb" train --lambda 0.01 --out "$t" --data "$dir/nowhere"
expect_error "train bad res" 2 "$t" -- "$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$t" --res 64,x
expect_error "train output not .snc" 2 "$dir/t.vdb" -- "$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/t.vdb"
expect_error "train resume without checkpoint" 1 "$t" -- "$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$t" --resume
mkdir -p "$dir/tempty"
expect_error "train folder without meshes" 1 "$t" -- "$sirvdb" train --data "$dir/tempty" --lambda 0.01 --out "$t" --val none
if "$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$t" --steps 3 --res 64 --val "$dir/tdata" --val-res 64 \
     --val-count 1 --val-samples 2000 >"$dir/stdout" 2>&1 && [ -s "$t" ] && [ -s "$t.ckpt" ] && [ -s "$dir/t.txt" ] &&
   grep -q "^step 3/3 .*vox/s" "$dir/stdout" && grep -q "^validation at step 3" "$dir/stdout" &&
   grep -q "^steps: 3" "$dir/t.txt"; then ok; else bad "train 3 steps: $(cat "$dir/stdout")"; fi
if "$sirvdb" info "$t" >/dev/null; then ok; else bad "the trained model does not load"; fi
if "$sirvdb" compress "$ref" "$dir/t.sirz" --res 64 --model "$t" >/dev/null; then ok; else bad "compress with the trained model"; fi
cp "$t" "$dir/t3.snc"
if "$sirvdb" train --data "$dir/tdata" --out "$t" --steps 5 --res 64 --val none --resume >"$dir/stdout" 2>&1 &&
   grep -q "resuming .* at step 3 of 5" "$dir/stdout" && grep -q "^step 4/5" "$dir/stdout" &&
   ! grep -q "^step [123]/" "$dir/stdout" && grep -q "^steps: 5 (this session from step 3)" "$dir/t.txt"; then ok
else bad "train --resume: $(cat "$dir/stdout")"; fi
# a fixed seed on one device gives the same model twice (the cache is reused the second time)
"$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/d1.snc" --cache "$dir/tcache" --steps 2 --res 64 --val none >/dev/null 2>&1
"$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/d2.snc" --cache "$dir/tcache" --steps 2 --res 64 --val none >"$dir/stdout" 2>&1
if [ -s "$dir/d1.snc" ] && cmp -s "$dir/d1.snc" "$dir/d2.snc"; then ok; else bad "train is not deterministic"; fi
if ! grep -q "^cache:" "$dir/stdout"; then ok; else bad "train rebuilt a cached SIR"; fi
# several crops per step: another model than one crop, the batch kept across --resume
"$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/b2.snc" --cache "$dir/tcache" --steps 1 --res 64 --val none --batch 2 >/dev/null 2>&1
if "$sirvdb" train --data "$dir/tdata" --out "$dir/b2.snc" --cache "$dir/tcache" --steps 2 --res 64 --val none --resume >"$dir/stdout" 2>&1 &&
   grep -q "^batch: 2 crops per step" "$dir/stdout" && grep -q "^batch 2$" "$dir/b2.snc.ckpt.data" &&
   ! cmp -s "$dir/d1.snc" "$dir/b2.snc"; then ok; else bad "train --batch 2: $(cat "$dir/stdout")"; fi
expect_error "train --batch 0" 2 "$dir/b0.snc" -- "$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/b0.snc" --batch 0
# the occupancy weight: another model, kept by --resume, changed by --resume --bce-weight
"$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/w.snc" --cache "$dir/tcache" --steps 2 --res 64 --val none --bce-weight 0.5 >/dev/null 2>&1
if [ -s "$dir/w.snc" ] && ! cmp -s "$dir/d1.snc" "$dir/w.snc" && grep -q "^occupancy BCE weight: 0.5 " "$dir/w.txt" &&
   grep -q "^occupancy BCE weight: 0.01 " "$dir/d1.txt"; then ok; else bad "train --bce-weight 0.5: $(cat "$dir/w.txt")"; fi
if "$sirvdb" train --data "$dir/tdata" --out "$dir/w.snc" --cache "$dir/tcache" --steps 3 --res 64 --val none --resume >"$dir/stdout" 2>&1 &&
   grep -q "^occupancy BCE weight: 0.5 " "$dir/w.txt" && ! grep -q "BCE weight" "$dir/stdout" &&
   "$sirvdb" train --data "$dir/tdata" --out "$dir/w.snc" --cache "$dir/tcache" --steps 4 --res 64 --val none --resume \
     --bce-weight 0.05 >"$dir/stdout" 2>&1 && grep -q "^note: occupancy BCE weight 0.05 (the checkpoint's 0.5)" "$dir/stdout" &&
   grep -q "^occupancy BCE weight: 0.05 " "$dir/w.txt"; then ok; else bad "train --resume --bce-weight: $(cat "$dir/stdout")"; fi
expect_error "train --bce-weight -1" 2 "$dir/w0.snc" -- "$sirvdb" train --data "$dir/tdata" --lambda 0.01 --out "$dir/w0.snc" --bce-weight -1
# a checkpoint reproduces the next step's loss bit for bit
if "$sirvdb" train --data "$dir/tdata" --out "$t" --steps 5 --res 64 --val none --check-resume >"$dir/stdout" 2>&1 &&
   grep -q "bit-exact" "$dir/stdout"; then ok; else bad "train --check-resume: $(cat "$dir/stdout")"; fi
# a variable-rate model: rates give different sizes, a rate past its rows is a usage error
vr=$dir/vr.snc
if "$sirvdb" train --data "$dir/tdata" --lambda 0.001,0.1 --rates 3 --out "$vr" --steps 2 --res 64 --val none \
     --cache "$dir/tcache" >"$dir/stdout" 2>&1 &&
   "$sirvdb" compress "$ref" "$dir/r0.sirz" --res 64 --model "$vr" --rate 0 >/dev/null &&
   "$sirvdb" compress "$ref" "$dir/r2.sirz" --res 64 --model "$vr" --rate 2 >/dev/null &&
   "$sirvdb" decompress "$dir/r0.sirz" "$dir/r0.ply" --model "$vr" >/dev/null &&
   ! cmp -s "$dir/r0.sirz" "$dir/r2.sirz"; then ok; else bad "variable-rate train/compress: $(cat "$dir/stdout")"; fi
expect_error "rate past the model's rows" 2 "$dir/r5.sirz" -- "$sirvdb" compress "$ref" "$dir/r5.sirz" --res 64 --model "$vr" --rate 5
expect_error "rate of a one-rate model" 2 "$dir/r1.sirz" -- "$sirvdb" compress "$ref" "$dir/r1.sirz" --res 64 --model medium --rate 1

# a hostile .vdb is parsed in a child process with limits: a 100-byte truncated file took
# 11 s and 3.7 GB inside OpenVDB; now a clean error at once
"$sirvdb" mesh2vdb "$ref" "$dir/whole.vdb" --res 128 >/dev/null
head -c 100 "$dir/whole.vdb" >"$dir/trunc.vdb"
t0=$(date +%s.%N)
expect_error "truncated .vdb" 1 "$dir/trunc.ply" -- "$sirvdb" vdb2mesh "$dir/trunc.vdb" "$dir/trunc.ply"
# (a sanitized build has no heap limit for its reader, ASan's shadow memory forbids one)
limit=3; [ -n "${SIRVDB_SANITIZED:-}" ] && limit=30
if awk -v a="$t0" -v b="$(date +%s.%N)" -v l=$limit 'BEGIN { exit !(b - a < l) }'; then ok; else bad "truncated .vdb took over $limit s"; fi
expect_error "truncated .vdb (info)" 1 "$dir/none" -- "$sirvdb" info "$dir/trunc.vdb"
# the reader is given up only when it stops moving, not when it is slow: with the stall
# interval cut to 20 ms a read of a few hundred ms (while its reader computes and sends)
# still succeeds (a wall-clock limit killed a paused, nice'd training run's cache read)
"$sirvdb" mesh2vdb "$ref" "$dir/big.vdb" --res 384 >/dev/null
if SIRVDB_VDB_READ_STALL=0.02 "$sirvdb" vdb2mesh "$dir/big.vdb" "$dir/big.ply" >/dev/null 2>"$dir/stderr"; then ok
else bad "a slow .vdb read given up: $(cat "$dir/stderr")"; fi

# VFX conventions: decompress writes a standard level set (half width 3) with the grid name
# asked for, which compresses back (trimmed to our band); STL output
"$sirvdb" compress "$ref" "$dir/vfx.sirz" --res 64 >/dev/null
if "$sirvdb" decompress "$dir/vfx.sirz" "$dir/vfx.vdb" --grid-name density >/dev/null &&
   "$sirvdb" info "$dir/vfx.vdb" | grep -q '"density"' &&
   "$sirvdb" info "$dir/vfx.vdb" | grep -q "half band width 3 voxels" &&
   "$sirvdb" decompress "$dir/vfx.sirz" "$dir/vfx0.vdb" --half-width 0 >/dev/null &&
   "$sirvdb" info "$dir/vfx0.vdb" | grep -q "half band width 1.732 voxels" &&
   "$sirvdb" compress "$dir/vfx.vdb" "$dir/vfx2.sirz" >/dev/null &&
   "$sirvdb" decompress "$dir/vfx.sirz" "$dir/vfx.stl" >/dev/null && "$sirvdb" info "$dir/vfx.stl" | grep -q "faces"; then ok
else bad "half width / grid name / STL output"; fi
# homer at K = 64 is a band whose holes make OpenVDB's levelSetRebuild leak (its mesh came
# back with 402 vertices of 5,000): the widened band must keep the whole surface
if command -v vdb_tool >/dev/null && "$sirvdb" decompress "$dir/vfx.sirz" "$dir/vfx.ply" >/dev/null &&
   vdb_tool -quiet -read "$dir/vfx.vdb" -ls2mesh -write "$dir/vfx_vt.obj"; then
  a=$(grep -c '^v ' "$dir/vfx_vt.obj"); b=$("$sirvdb" info "$dir/vfx.ply" | awk '$1 == "vertices" {print $2}')
  if awk -v a="$a" -v b="$b" 'BEGIN { exit !(a >= 0.9 * b && a <= 1.1 * b) }'; then ok
  else bad "half width 3 at K=64: vdb_tool meshes $a vertices, our decode has $b"; fi
fi

# rate control: the largest K that fits a budget, an impossible one names the smallest size
if "$sirvdb" compress "$ref" "$dir/fit.sirz" --size 3000 >"$dir/stdout" 2>&1 && [ "$(stat -c %s "$dir/fit.sirz")" -le 3000 ] &&
   grep -q "^rate control: K=" "$dir/stdout"; then ok; else bad "--size 3000: $(cat "$dir/stdout")"; fi
# without --rate the default model's row below is searched too, and of the two files that
# fit, the one written decodes closer to the input (as eval measures it)
both=$(sed -n 's/^  rate control: K=[0-9]* rate [0-9.]* ([0-9]* bytes) decodes to surface Chamfer-L1 \([0-9.e-]*\), K=[0-9]* rate [0-9.]* ([0-9]* bytes) to \([0-9.e-]*\)$/\1 \2/p' "$dir/stdout")
if [ -n "$both" ] && "$sirvdb" decompress "$dir/fit.sirz" "$dir/fit.ply" --quiet &&
   e=$("$sirvdb" eval "$ref" "$dir/fit.ply" --json | sed -n 's/^ *"surface_chamfer_l1": *\([0-9.e+-]*\),*$/\1/p') &&
   echo "$both" | awk -v e="$e" '{ m = $1 < $2 ? $1 : $2; d = e - m; exit !(e > 0 && (d < 0 ? -d : d) <= 0.005 * m) }'; then ok
else bad "--size 3000, the row below: '$both' '${e:-}' $(cat "$dir/stdout")"; fi
expect_error "budget below the smallest file" 1 "$dir/fit2.sirz" -- "$sirvdb" compress "$ref" "$dir/fit2.sirz" --size 100
# a target no file within the decode memory reaches: an error naming the best error reached
# (at 300M a tiled decode reaches it: K=552; at 200M neither encoder nor decoder tiles fit from K=192 on)
# --error: the file meets its target as eval measures it; without --rate both of the default
# model's rows around its default are searched, and the file is no larger than rate 1's
if "$sirvdb" compress "$ref" "$dir/err.sirz" --error 0.004 >"$dir/stdout" 2>&1 &&
   grep -q "rate control: K=[0-9]* rate 1.000: " "$dir/stdout" && grep -q "rate control: K=[0-9]* rate 0.000: " "$dir/stdout" &&
   "$sirvdb" compress "$ref" "$dir/err1.sirz" --error 0.004 --rate 1 >"$dir/stdout1" 2>&1 && ! grep -q "rate 0.000" "$dir/stdout1" &&
   [ "$(stat -c %s "$dir/err.sirz")" -le "$(stat -c %s "$dir/err1.sirz")" ] &&
   "$sirvdb" decompress "$dir/err.sirz" "$dir/err.ply" --quiet &&
   e=$("$sirvdb" eval "$ref" "$dir/err.ply" --json | sed -n 's/^ *"surface_chamfer_l1": *\([0-9.e+-]*\),*$/\1/p') &&
   awk -v e="$e" 'BEGIN { exit !(e > 0 && e <= 0.004) }'; then ok
else bad "--error 0.004: '${e:-}' $(stat -c %s "$dir/err.sirz" "$dir/err1.sirz" 2>&1 | tr '\n' ' ') $(cat "$dir/stdout")"; fi
expect_error "--error beyond --max-memory" 1 "$dir/mm.sirz" -- "$sirvdb" compress "$ref" "$dir/mm.sirz" --error 0.0002 --max-memory 200M
if grep -q "no setting whose decode fits --max-memory .* the best reached is" "$dir/stderr"; then ok; else bad "--max-memory message: $(cat "$dir/stderr")"; fi
expect_error "--size with --res" 2 "$dir/fit3.sirz" -- "$sirvdb" compress "$ref" "$dir/fit3.sirz" --size 3000 --res 64
# a file whose one-pass decode would not fit --max-memory is written for the tiled decoder
# (the header names its tiles), which decodes it within that memory to a watertight surface close to
# the one-pass decode's
if "$sirvdb" compress "$ref" "$dir/t1.sirz" --res 512 --quiet && "$sirvdb" compress "$ref" "$dir/tt.sirz" --res 512 --max-memory 500M >"$dir/stdout" 2>&1 &&
   grep -q "decoder in [0-9]* tiles of [0-9]*" "$dir/stdout" && "$sirvdb" info "$dir/tt.sirz" | grep -q "tiles of [0-9]* voxels a side" &&
   "$sirvdb" decompress "$dir/t1.sirz" "$dir/t1.ply" --quiet &&
   "$sirvdb" decompress "$dir/tt.sirz" "$dir/tt.ply" --max-memory 500M >"$dir/stdout" 2>&1 && grep -q "decoded in [0-9]* tiles" "$dir/stdout"; then
  e1=$("$sirvdb" eval "$ref" "$dir/t1.ply" --json | sed -n 's/.*"surface_chamfer_l1": \([0-9.e+-]*\).*/\1/p')
  et=$("$sirvdb" eval "$ref" "$dir/tt.ply" --json | sed -n 's/.*"surface_chamfer_l1": \([0-9.e+-]*\).*/\1/p')
  be=$("$sirvdb" info "$dir/tt.ply" | sed -n 's/^ *boundary edges *\([0-9]*\).*/\1/p')
  if awk -v a="$e1" -v b="$et" 'BEGIN{exit !(b <= 1.03 * a)}' && [ "$be" = 0 ]; then ok
  else bad "tiled decode: surface Chamfer-L1 $et against one pass $e1, $be boundary edges"; fi
else bad "tiled file at K=512: $(cat "$dir/stdout")"; fi
# a decode over --max-memory: refused up front with the numbers, nothing written
if "$sirvdb" compress "$ref" "$dir/dm.sirz" --quiet; then
  expect_error "decompress over --max-memory" 1 "$dir/dm.ply" -- "$sirvdb" decompress "$dir/dm.sirz" "$dir/dm.ply" --max-memory 150M
  if grep -q "decoding needs about [0-9]* MiB .* more than the 150 MiB allowed" "$dir/stderr"; then ok; else bad "decode memory message: $(cat "$dir/stderr")"; fi
else bad "compress for the decode memory check"; fi
# an encoder budget no tile fits: refused with the memory it needs, no file written
expect_error "--max-memory below the encoder's need" 1 "$dir/em.sirz" -- "$sirvdb" compress "$ref" "$dir/em.sirz" --max-memory 129M
if grep -q "the encoder needs about [0-9]* MiB for this band even in tiles" "$dir/stderr"; then ok; else bad "encoder memory message: $(cat "$dir/stderr")"; fi
# a variable-rate model: the rate then fills what the K step left, never past the budget
# (the default row's file, the first of the two the row below is weighed against)
if "$sirvdb" compress "$ref" "$dir/fitk.sirz" --size 3000 --model "$vr" --rate 1 --quiet &&
   "$sirvdb" compress "$ref" "$dir/fitr.sirz" --size 3000 --model "$vr" >"$dir/stdout" 2>&1 &&
   grep -q "^rate control: K=[0-9]*, rate [0-9.]*, " "$dir/stdout" &&
   first=$(sed -n 's/^  rate control: K=[0-9]* rate [0-9.]* (\([0-9]*\) bytes) decodes to .*/\1/p' "$dir/stdout") &&
   [ -n "$first" ] && [ "$first" -le 3000 ] && [ "$first" -ge "$(stat -c %s "$dir/fitk.sirz")" ] &&
   [ "$(stat -c %s "$dir/fitr.sirz")" -le 3000 ] &&
   "$sirvdb" decompress "$dir/fitr.sirz" "$dir/fitr.ply" --model "$vr" --quiet; then ok
else bad "--size with a variable-rate model: $(stat -c %s "$dir/fitk.sirz" "$dir/fitr.sirz" 2>&1 | tr '\n' ' ') $(cat "$dir/stdout")"; fi

# encoder effort: deterministic (two runs, the same bytes), decoded by the unchanged decoder
if "$sirvdb" compress "$ref" "$dir/e1.sirz" --res 64 --effort 2 --quiet && "$sirvdb" compress "$ref" "$dir/e2.sirz" --res 64 --effort 2 --quiet &&
   cmp -s "$dir/e1.sirz" "$dir/e2.sirz" && "$sirvdb" decompress "$dir/e1.sirz" "$dir/e1.ply" --quiet; then ok; else bad "--effort 2"; fi
# effort 3 (latent refinement): the same bytes twice, says what it did (and the price of
# a bit along K: effort 0 at K = 48 and 64), decodes
if "$sirvdb" compress "$ref" "$dir/r1.sirz" --res 48 --effort 3 >"$dir/stdout" 2>&1 &&
   "$sirvdb" compress "$ref" "$dir/r2.sirz" --res 48 --effort 3 --quiet && cmp -s "$dir/r1.sirz" "$dir/r2.sirz" &&
   grep -q "effort 3: 4 refinement steps" "$dir/stdout" && grep -q "effort 3 priced by K (.* s): K=48 .* K=64 " "$dir/stdout" &&
   "$sirvdb" decompress "$dir/r1.sirz" "$dir/r1.ply" --quiet; then ok
else bad "--effort 3: $(cat "$dir/stdout")"; fi
# at the default model's default rate (1) effort 3 also tries rate 0 at K, and the file is at
# rate 0 exactly when that point lay below the curve along K (the line says which); a rate
# that was asked for is kept
lo=$(sed -n 's/^  effort 3: rate 0.000 at K=48 [0-9]* bytes at [0-9.e-]*: \([a-z]*\) the curve along K.*/\1/p' "$dir/stdout")
r1=$("$sirvdb" info "$dir/r1.sirz" | sed -n 's/^ *rate position *\([0-9.]*\).*/\1/p')
if { [ "$lo" = below ] && [ "$r1" = 0.000 ]; } || { [ "$lo" = above ] && [ "$r1" = 1.000 ]; }; then ok
else bad "effort 3, the rate below: '$lo', file at rate '$r1': $(cat "$dir/stdout")"; fi
if "$sirvdb" compress "$ref" "$dir/r3.sirz" --res 48 --effort 3 --rate 1 >"$dir/stdout" 2>&1 && ! grep -q "rate 0.000 at K" "$dir/stdout" &&
   "$sirvdb" info "$dir/r3.sirz" | grep -q "rate position *1.000"; then ok
else bad "--effort 3 --rate 1 tried another rate: $(cat "$dir/stdout")"; fi
# rate control at an effort, to stdout: the tries go to stderr, the stream stays clean
if "$sirvdb" compress "$ref" - --size 1500 --effort 3 >"$dir/fit_e.sirz" 2>"$dir/stderr" &&
   [ "$(stat -c %s "$dir/fit_e.sirz")" -le 1500 ] && grep -q "rate control: K=" "$dir/stderr" &&
   "$sirvdb" decompress "$dir/fit_e.sirz" "$dir/fit_e.ply" --quiet; then ok
else bad "--size --effort 3 to stdout: $(cat "$dir/stderr")"; fi
expect_error "effort out of range" 2 "$dir/e3.sirz" -- "$sirvdb" compress "$ref" "$dir/e3.sirz" --effort 10

# --quiet prints nothing
if [ -z "$("$sirvdb" compress "$ref" "$dir/q.sirz" --res 32 --quiet 2>&1)" ] &&
   [ -z "$("$sirvdb" decompress "$dir/q.sirz" "$dir/q.ply" --quiet 2>&1)" ] && [ -s "$dir/q.ply" ]; then ok
else bad "--quiet"; fi

# outputs that are not regular files are refused, never written through or replaced
echo keep >"$dir/victim"
ln -s "$dir/victim" "$dir/link.vdb"
"$sirvdb" mesh2vdb "$ref" "$dir/link.vdb" --res 32 >/dev/null 2>"$dir/stderr"
if [ $? = 1 ] && [ -L "$dir/link.vdb" ] && [ "$(cat "$dir/victim")" = keep ] && grep -q "not a regular file" "$dir/stderr" &&
   ! ls -a "$dir" | grep -q sirvdb-; then ok; else bad "symlink output: $(cat "$dir/stderr")"; fi
ln -s "$dir/victim" "$dir/link.sirz"
"$sirvdb" compress "$ref" "$dir/link.sirz" --res 32 >/dev/null 2>"$dir/stderr"
if [ $? = 1 ] && [ "$(cat "$dir/victim")" = keep ]; then ok; else bad "symlink .sirz output: $(cat "$dir/stderr")"; fi

echo "$pass passed, $fails failed"
[ "$fails" = 0 ]
