#!/usr/bin/env bash
# Pictures of decoded sequence frames next to their inputs (benchmarks/RESULTS.md,
# "Sequences"): the level-set morph (a sphere through a torus: the topology changes) and
# the bent lion, 120 frames each coded as every 5th at K (default 128) into one .sirs;
# frames 1, 56 and 116 decoded alone (--frame, our band as it is, so a dropped voxel
# shows) and drawn by vdb_render beside the input's band.
#   benchmarks/sequence_strip.sh OUT.png [K]
set -euo pipefail
out=$1 K=${2:-128}
root=$(cd "$(dirname "$0")/.." && pwd)
s=$root/build/sirvdb seqgen=$root/build/tests/seqgen
t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
mkdir -p "$t/mo" "$t/li" "$t/mo5" "$t/li5"
"$seqgen" morph "$t/mo" f 120 40 >/dev/null
"$seqgen" bend "${SIRVDB_MESHES:-$root/../shared/meshes}/test/animals__cgal-lion.ply" "$t/li" f 120 >/dev/null
for ((i = 1; i <= 120; i += 5)); do n=$(printf %04d $i); ln -s "$t/mo/f.$n.vdb" "$t/mo5/"; ln -s "$t/li/f.$n.ply" "$t/li5/"; done
"$s" compress "$t/mo5" "$t/mo.sirs" --res "$K" --quiet
"$s" compress "$t/li5" "$t/li.sirs" --res "$K" --quiet
files=()
for seq in mo li; do
  for f in 1 56 116; do
    n=$(printf %04d $f)
    "$s" decompress "$t/$seq.sirs" "$t/$seq-$n-dec.vdb" --frame $f --half-width 0 --quiet
    if [ $seq = mo ]; then cp "$t/mo/f.$n.vdb" "$t/$seq-$n-in.vdb"; cam=(-translate 3.5,2,4 -lookat 0,0,0)
    else "$s" mesh2vdb "$t/li/f.$n.ply" "$t/$seq-$n-in.vdb" --res "$K" --quiet; cam=(-translate 2.2,0.8,0.6 -lookat 0,0,0); fi
    for k in in dec; do
      vdb_render "$t/$seq-$n-$k.vdb" "$t/$seq-$n-$k.png" -res 320x240 -samples 2 "${cam[@]}" >/dev/null
      files+=("$t/$seq-$n-$k.png")
    done
  done
done
# rows: the three frames; columns: morph input, morph decoded, lion input, lion decoded
grid=()
for r in 0 1 2; do grid+=("${files[$((2 * r))]}" "${files[$((2 * r + 1))]}" "${files[$((6 + 2 * r))]}" "${files[$((6 + 2 * r + 1))]}"); done
python3 "$root/benchmarks/png_grid.py" "$out" 4 "${grid[@]}"
echo "sequence_strip.sh: $out (rows: frames 1, 56, 116; columns: morph input | decoded, lion input | decoded; K=$K)"
