#!/usr/bin/env bash
# Frame sequences end to end (.sirs, src/codec/FORMAT_sirs.md): compress a pattern, a
# folder and a range, decode all frames, one frame (random access, bit-exact with the full
# decode) and a range, level-set frames in and out, and bad input refused with one error
# line, a non-zero exit and no output.
# usage: sequence_test.sh SIRVDB SEQGEN EXAMPLE_MESH
set -u
sirvdb=$1
seqgen=$2
mesh=$3
source "$(dirname "$0")/cli_lib.sh"
# surface Chamfer-L1 of TEST against REF
chamfer() { "$sirvdb" eval "$1" "$2" --samples 4000 --json | sed -n 's/.*"surface_chamfer_l1": *\([0-9.e+-]*\).*/\1/p'; }

mkdir -p "$dir/f" "$dir/out" "$dir/folder"
"$seqgen" squash "$mesh" "$dir/f" sq 4 >/dev/null || bad "seqgen squash"
"$seqgen" morph "$dir/f" mo 3 12 >/dev/null || bad "seqgen morph"
cp "$dir"/f/sq.*.ply "$dir/folder/"

# --- a pattern: every file it matches, one grid, and back ---
if "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/s.sirs" --res 48 >"$dir/c.txt" &&
   grep -q "4 frames (1..4), one grid K=48" "$dir/c.txt" && "$sirvdb" info "$dir/s.sirs" >"$dir/i.txt" &&
   grep -q "sirvdb sequence, 4 frames (1..4)" "$dir/i.txt"; then ok; else bad "compress a pattern: $(cat "$dir/c.txt")"; fi
if "$sirvdb" decompress "$dir/s.sirs" "$dir/out/d.%04d.ply" >"$dir/d.txt" && [ "$(ls "$dir/out" | wc -l)" = 4 ]; then ok
else bad "decompress every frame: $(cat "$dir/d.txt")"; fi
# each frame where its input is (one grid in world space), at about the error of a K=48
# decode of the mesh alone (homer: 0.0083; the squashed frames 0.0109)
for i in 1 2 3 4; do
  e=$(chamfer "$dir/f/sq.000$i.ply" "$dir/out/d.000$i.ply")
  if awk -v e="$e" 'BEGIN {exit !(e > 0 && e < 0.015)}'; then ok; else bad "frame $i: surface Chamfer-L1 '$e'"; fi
done
# the squashed middle frames are not the first frame: the decode follows the motion
e=$(chamfer "$dir/f/sq.0001.ply" "$dir/out/d.0003.ply")
if awk -v e="$e" 'BEGIN {exit !(e > 0.03)}'; then ok; else bad "frame 3 decodes like frame 1 ($e)"; fi

# --- random access: one frame alone, the same bytes as in the full decode ---
if "$sirvdb" decompress "$dir/s.sirs" "$dir/one.ply" --frame 3 --quiet && cmp -s "$dir/one.ply" "$dir/out/d.0003.ply"; then ok
else bad "--frame 3 differs from the full decode's frame 3"; fi
if "$sirvdb" decompress "$dir/s.sirs" "$dir/r.####.ply" --frames 2-3 --quiet && [ -s "$dir/r.0002.ply" ] &&
   [ -s "$dir/r.0003.ply" ] && [ ! -e "$dir/r.0001.ply" ] && [ ! -e "$dir/r.0004.ply" ]; then ok
else bad "--frames 2-3"; fi

# --- inter-frame coding: frames predicted from the one before where that is smaller
# (frame 3 of the squash repeats frame 2), none with --key-interval 1, which is larger;
# both decode to the same frames ---
npred() { "$sirvdb" info "$1" | sed -n 's/.*; \([0-9]*\) predicted from the frame before$/\1/p'; }
if "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/k1.sirs" --res 48 --key-interval 1 --quiet &&
   [ "$(npred "$dir/k1.sirs")" = 0 ] && [ "$(npred "$dir/s.sirs")" -ge 1 ] &&
   [ "$(stat -c %s "$dir/s.sirs")" -lt "$(stat -c %s "$dir/k1.sirs")" ]; then ok
else bad "predicted frames: $(npred "$dir/s.sirs") ($(stat -c %s "$dir/s.sirs") bytes), with --key-interval 1 $(npred "$dir/k1.sirs") ($(stat -c %s "$dir/k1.sirs") bytes)"; fi
mkdir -p "$dir/k1out"
if "$sirvdb" decompress "$dir/k1.sirs" "$dir/k1out/d.%04d.ply" --quiet &&
   for i in 1 2 3 4; do cmp -s "$dir/k1out/d.000$i.ply" "$dir/out/d.000$i.ply" || exit 1; done; then ok
else bad "the predicted frames decode to other surfaces than the frames coded alone"; fi
# a version 3 file (written by sirvdb 0.9.0: homer bent over 5 frames, K = 48, 4 frames
# predicted) decodes to the same surfaces as the same frames coded alone by that binary;
# new files are version 4 (differences from the reference coded as such)
fx=$(dirname "$0")/fuzz/corpus/fuzz_sirs
mkdir -p "$dir/v3p" "$dir/v3a"
if "$sirvdb" info "$fx/bend5_k48_v3_predicted.sirs" | grep -q "format version *3" &&
   [ "$(npred "$fx/bend5_k48_v3_predicted.sirs")" = 4 ] &&
   "$sirvdb" decompress "$fx/bend5_k48_v3_predicted.sirs" "$dir/v3p/d.%04d.ply" --quiet &&
   "$sirvdb" decompress "$fx/bend5_k48_v3_alone.sirs" "$dir/v3a/d.%04d.ply" --quiet &&
   for i in 1 2 3 4 5; do cmp -s "$dir/v3p/d.000$i.ply" "$dir/v3a/d.000$i.ply" || exit 1; done; then ok
else bad "a version 3 sequence's predicted frames decode to other surfaces than its frames coded alone"; fi
if "$sirvdb" info "$dir/s.sirs" | grep -q "format version *4"; then ok; else bad "a new sequence is not version 4"; fi
expect_error "--key-interval of one mesh" 2 "$dir/x.sirz" -- "$sirvdb" compress "$mesh" "$dir/x.sirz" --key-interval 4
expect_error "--key-interval 0" 2 "$dir/x.sirs" -- "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/x.sirs" --key-interval 0

# --- the same frames as a folder, as #### and as a range: the same file ---
"$sirvdb" compress "$dir/folder" "$dir/s2.sirs" --res 48 --quiet && cmp -s "$dir/s.sirs" "$dir/s2.sirs" && ok ||
  bad "a folder of the same frames gives another file"
"$sirvdb" compress "$dir/f/sq.####.ply" "$dir/s3.sirs" --res 48 --frames 1-4 --quiet && cmp -s "$dir/s.sirs" "$dir/s3.sirs" && ok ||
  bad "#### with --frames 1-4 gives another file"
if "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/s4.sirs" --res 48 --frames 2-3 --quiet &&
   "$sirvdb" info "$dir/s4.sirs" | grep -q "2 frames (2..3)"; then ok; else bad "--frames 2-3 on compress"; fi

# --- level-set frames (a topology change) in, level sets out ---
if "$sirvdb" compress "$dir/f/mo.%04d.vdb" "$dir/m.sirs" --res 48 --quiet &&
   "$sirvdb" decompress "$dir/m.sirs" "$dir/out/m.%04d.vdb" --quiet && [ -s "$dir/out/m.0003.vdb" ] &&
   "$sirvdb" vdb2mesh "$dir/out/m.0002.vdb" "$dir/m2.ply" >/dev/null; then ok; else bad "level-set frames"; fi
# without --res, level sets that share a transform keep their voxels: the decoded cache
# has the input's voxel size (as one foreign .vdb does)
vs() { "$sirvdb" info "$1" | sed -n 's/^ *voxel size *\([0-9.e+-]*\).*/\1/p' | head -1; }
if "$sirvdb" compress "$dir/f/mo.%04d.vdb" "$dir/mv.sirs" >"$dir/mv.txt" && grep -q "at their own voxel size" "$dir/mv.txt" &&
   "$sirvdb" decompress "$dir/mv.sirs" "$dir/out/mv.%04d.vdb" --quiet && [ -n "$(vs "$dir/f/mo.0001.vdb")" ] &&
   [ "$(vs "$dir/out/mv.0003.vdb")" = "$(vs "$dir/f/mo.0001.vdb")" ]; then ok
else bad "level sets at their own voxels: $(cat "$dir/mv.txt"), voxel $(vs "$dir/out/mv.0003.vdb") vs $(vs "$dir/f/mo.0001.vdb")"; fi
"$sirvdb" vdb2mesh "$dir/out/mv.0002.vdb" "$dir/mv2.ply" >/dev/null
e=$(chamfer "$dir/f/mo.0002.vdb" "$dir/mv2.ply")
if awk -v e="$e" 'BEGIN {exit !(e > 0 && e < 0.02)}'; then ok; else bad "level-set frame 2 at its own voxels: '$e'"; fi
# the decoded middle frame against its own input (0.0122 when written) and the first's
e=$(chamfer "$dir/f/mo.0002.vdb" "$dir/m2.ply")
if awk -v e="$e" 'BEGIN {exit !(e > 0 && e < 0.018)}'; then ok; else bad "level-set frame 2: surface Chamfer-L1 '$e'"; fi
e=$(chamfer "$dir/f/mo.0001.vdb" "$dir/m2.ply")
if awk -v e="$e" 'BEGIN {exit !(e > 0.05)}'; then ok; else bad "level-set frame 2 decodes like frame 1 ($e)"; fi

# --- --fit-decoder: the decoder fitted to the frames; sent only when it pays for its bytes
# (a few hundred bytes of frames here: usually not; test_fit checks the update itself) ---
if "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/sf.sirs" --res 40 --fit-steps 8 >"$dir/cf.txt" 2>&1 &&
   grep -q "decoder fitted: 8 steps" "$dir/cf.txt" && "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/sp.sirs" --res 40 --quiet &&
   "$sirvdb" decompress "$dir/sf.sirs" "$dir/out/fit.%04d.ply" --quiet && "$sirvdb" decompress "$dir/sp.sirs" "$dir/out/plain.%04d.ply" --quiet
then ok; else bad "--fit-decoder: $(cat "$dir/cf.txt")"; fi
if grep -q "no update pays" "$dir/cf.txt"; then
  # none sent: the very file the shipped decoder makes
  if cmp -s "$dir/sf.sirs" "$dir/sp.sirs" && ! "$sirvdb" info "$dir/sf.sirs" | grep -q "decoder update"; then ok
  else bad "--fit-decoder without an update differs from the plain sequence"; fi
else
  # sent: the same latents, a decoder closer on these frames, random access, a damaged update refused
  fit=0 plain=0
  for i in 1 2 3 4; do
    fit=$(awk -v a="$fit" -v b="$(chamfer "$dir/f/sq.000$i.ply" "$dir/out/fit.000$i.ply")" 'BEGIN {print a + b}')
    plain=$(awk -v a="$plain" -v b="$(chamfer "$dir/f/sq.000$i.ply" "$dir/out/plain.000$i.ply")" 'BEGIN {print a + b}')
  done
  if awk -v f="$fit" -v p="$plain" 'BEGIN {exit !(f > 0 && f < p)}'; then ok; else bad "fitted decoder error $fit, shipped $plain"; fi
  if "$sirvdb" decompress "$dir/sf.sirs" "$dir/fit2.ply" --frame 2 --quiet && cmp -s "$dir/fit2.ply" "$dir/out/fit.0002.ply"; then ok
  else bad "--frame 2 of a fitted sequence differs from the full decode"; fi
  cp "$dir/sf.sirs" "$dir/su.sirs" && printf '\x5a' | dd of="$dir/su.sirs" bs=1 seek=140 conv=notrunc 2>/dev/null
  expect_error "a damaged decoder update" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/su.sirs" "$dir/x.ply" --frame 1
fi
expect_error "--fit-decoder on one mesh" 2 "$dir/one.sirz" -- "$sirvdb" compress "$mesh" "$dir/one.sirz" --fit-decoder

# --- bad input ---
o="$dir/bad.sirs"
expect_error "--size on a sequence" 2 "$o" -- "$sirvdb" compress "$dir/f/sq.%04d.ply" "$o" --size 5000
expect_error "a sequence into a .sirz" 2 "$dir/bad.sirz" -- "$sirvdb" compress "$dir/f/sq.%04d.ply" "$dir/bad.sirz"
expect_error "a missing frame in --frames" 1 "$o" -- "$sirvdb" compress "$dir/f/sq.%04d.ply" "$o" --frames 1-9
expect_error "two frame fields" 1 "$o" -- "$sirvdb" compress "$dir/f/sq.%04d.%d.ply" "$o"
expect_error "a %s field" 1 "$o" -- "$sirvdb" compress "$dir/f/sq.%s.ply" "$o"
expect_error "a pattern matching nothing" 1 "$o" -- "$sirvdb" compress "$dir/f/none.%04d.ply" "$o"
mkdir -p "$dir/empty"
expect_error "an empty folder" 1 "$o" -- "$sirvdb" compress "$dir/empty" "$o"
expect_error "a sequence from stdin" 2 "$o" -- "$sirvdb" compress - "$o"
expect_error "bad --frames" 2 "$o" -- "$sirvdb" compress "$dir/f/sq.%04d.ply" "$o" --frames 4-2
expect_error "one output for four frames" 2 "$dir/x.ply" -- "$sirvdb" decompress "$dir/s.sirs" "$dir/x.ply"
expect_error "an absent --frame" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/s.sirs" "$dir/x.ply" --frame 7
"$sirvdb" compress "$mesh" "$dir/plain.sirz" --res 32 --quiet
expect_error "--frame of a .sirz" 2 "$dir/x.ply" -- "$sirvdb" decompress "$dir/plain.sirz" "$dir/x.ply" --frame 1
# damage: a byte of the head, a byte of the last frame, a truncation, a trailing byte
size=$(stat -c %s "$dir/s.sirs")
cp "$dir/s.sirs" "$dir/h.sirs" && printf '\x07' | dd of="$dir/h.sirs" bs=1 seek=100 conv=notrunc 2>/dev/null
expect_error "a damaged index" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/h.sirs" "$dir/x.ply" --frame 1
cp "$dir/s.sirs" "$dir/t.sirs" && printf '\x07' | dd of="$dir/t.sirs" bs=1 seek=$((size - 20)) conv=notrunc 2>/dev/null
expect_error "a damaged frame" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/t.sirs" "$dir/x.ply" --frame 4
if "$sirvdb" decompress "$dir/t.sirs" "$dir/x1.ply" --frame 1 --quiet; then ok; else bad "an intact frame of a damaged file"; fi
head -c $((size - 1)) "$dir/s.sirs" >"$dir/u.sirs"
expect_error "a truncated sequence" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/u.sirs" "$dir/x.ply" --frame 1
{ cat "$dir/s.sirs"; printf 'x'; } >"$dir/v.sirs"
expect_error "a trailing byte" 1 "$dir/x.ply" -- "$sirvdb" decompress "$dir/v.sirs" "$dir/x.ply" --frame 1
expect_error "info of a damaged index" 1 "$dir/none" -- "$sirvdb" info "$dir/h.sirs"

echo "$pass passed, $fails failed"
[ "$fails" = 0 ]
