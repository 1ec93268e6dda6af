#!/usr/bin/env bash
# Watertight in, watertight out? Every watertight mesh of a split (manifest.tsv) is
# compressed at K with a model, decoded to a mesh, and measured: the decoded mesh's
# boundary edges (`sirvdb info`: 0 means watertight), its surface Chamfer-L1 and
# Hausdorff against the input (`sirvdb eval`, 100,000 samples). One TSV row per mesh,
# then the summary issue 12 asks for: meshes decoded watertight (goal: 90%), boundary
# edges median, surface Hausdorff median (goal <= 0.02). Every file asks for the decoder's
# closing, and from --effort 1 on the encoder may set the face rule and the completion of
# 6-corner cubes too (decoder flags, FORMAT_sirz.md, version 5): the face_rule and six
# columns say whether it did, and each file with
# flags is also decoded without them (the same file rewritten as version 4: the *_without
# columns), so the flags' part is measured on the same bytes. band_edges: the boundary
# edges of the input's own band at K, uncompressed (mesh2vdb, vdb2mesh): parts thinner
# than a voxel open there already, so the goal is counted over the meshes whose band
# is watertight. islands: whether the file asks for the island flip (effort 1 and up,
# sirvdb 0.12). kept_s1, kept_s2: the share of the true voxels the decoder keeps at
# strides 1 and 2 (build/benchmarks/bench_kept; goal >= 99%), NA without that tool.
# usage: benchmarks/watertight.sh [--split test] [--res 256] [--model M] [--effort E]
#                                 [--sirvdb PATH] [--bench-kept PATH] [--out FILE.tsv]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
split=test; res=256; model=default; effort=0; sirvdb="$root/build/sirvdb"; out="$root/benchmarks/out/watertight.tsv"; kept="$root/build/benchmarks/bench_kept"
while [ $# -gt 0 ]; do
  case $1 in
    --split) split=$2; shift 2 ;;
    --res) res=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --effort) effort=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    --bench-kept) kept=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "watertight.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
. "$root/benchmarks/common.sh"
meshes="$root/../shared/meshes"
[ -f "$meshes/manifest.tsv" ] || { echo "watertight.sh: no $meshes/manifest.tsv" >&2; exit 1; }
[ -x "$sirvdb" ] || { echo "watertight.sh: no sirvdb at $sirvdb" >&2; exit 1; }
mkdir -p "$(dirname "$out")"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
mapfile -t files < <(awk -F'\t' -v s="$split" 'NR > 1 && $1 == s && $9 == "yes" {print $2}' "$meshes/manifest.tsv")
echo "watertight.sh: ${#files[@]} watertight meshes of $split, K = $res, model $model, effort $effort" >&2
printf 'mesh\tbytes\tboundary_edges\tsurface_chamfer_l1\tsurface_hausdorff\tface_rule\tboundary_edges_without\tsurface_chamfer_l1_without\tsurface_hausdorff_without\tsix\tband_edges\tislands\tkept_s1\tkept_s2\n' >"$out"
# measure MESH DECODED.ply: boundary edges, surface Chamfer-L1, surface Hausdorff (tab-separated)
measure() {
  local be j
  be=$("$sirvdb" info "$2" | awk '$1 == "boundary" && $2 == "edges" {print $3}')
  j=$("$sirvdb" eval "$1" "$2" --json)
  printf '%s\t%s\t%s' "$be" "$(echo "$j" | sed -n 's/.*"surface_chamfer_l1": \([0-9.e+-]*\).*/\1/p')" \
    "$(echo "$j" | sed -n 's/.*"surface_hausdorff": \([0-9.e+-]*\).*/\1/p')"
}
# a version 5 file without its decoder flags: version 4 (the flags byte at 61 dropped, CRC anew)
without_flags() {
  python3 - "$1" "$2" <<'PY'
import struct, sys, zlib
b = bytearray(open(sys.argv[1], 'rb').read())
assert b[:4] == b'SIRZ' and struct.unpack('<I', b[4:8])[0] == 5
b = b[:4] + struct.pack('<I', 4) + b[8:61] + b[62:-4]
open(sys.argv[2], 'wb').write(b + struct.pack('<I', zlib.crc32(b) & 0xffffffff))
PY
}
n=0
for f in "${files[@]}"; do
  n=$((n + 1)); m="$meshes/$f"; name=$(basename "$f" .ply)
  printf '\r[%d/%d] %s          ' "$n" "${#files[@]}" "$name" >&2
  band=NA
  if "$sirvdb" mesh2vdb "$m" "$work/b.vdb" --res "$res" --quiet && "$sirvdb" vdb2mesh "$work/b.vdb" "$work/b.ply" --quiet; then
    band=$("$sirvdb" info "$work/b.ply" | awk '$1 == "boundary" && $2 == "edges" {print $3}')
  fi
  if "$sirvdb" compress "$m" "$work/c.sirz" --res "$res" --model "$model" --effort "$effort" --quiet &&
     "$sirvdb" decompress "$work/c.sirz" "$work/d.ply" --model "$model" --quiet; then
    row=$(measure "$m" "$work/d.ply")
    "$sirvdb" info "$work/c.sirz" >"$work/info.txt"
    face=0 six=0
    if grep -q 'across crossed faces' "$work/info.txt"; then face=1; fi
    if grep -q 'completion *6 of 8' "$work/info.txt"; then six=1; fi
    isl=0 k1=NA k2=NA
    if grep -q 'island flip' "$work/info.txt"; then isl=1; fi
    if [ -x "$kept" ] && "$kept" --model "$model" "$m" "$work/c.sirz" >"$work/kept.txt"; then
      k1=$(sed -n '1s/.*stride 1: *\([0-9.]*\)%.*/\1/p' "$work/kept.txt"); k2=$(sed -n '1s/.*stride 2: *\([0-9.]*\)%.*/\1/p' "$work/kept.txt")
    fi
    if grep -q 'format version *5' "$work/info.txt"; then
      if without_flags "$work/c.sirz" "$work/c4.sirz" && "$sirvdb" decompress "$work/c4.sirz" "$work/d4.ply" --model "$model" --quiet; then
        rest="$face	$(measure "$m" "$work/d4.ply")"
      else
        rest="$face	NA	NA	NA"
      fi
    elif grep -q 'format version *4' "$work/info.txt"; then
      rest="$face	$row" # no decoder flags: the same decode
    else
      rest="$face	NA	NA	NA" # version 6 and up: the rewrite above knows version 5's layout only
    fi
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$(stat -c %s "$work/c.sirz")" "$row" "$rest" "$six" "$band" "$isl" "${k1:-NA}" "${k2:-NA}" >>"$out"
  else
    printf '%s\tNA\tNA\tNA\tNA\tNA\tNA\tNA\tNA\tNA\t%s\tNA\tNA\tNA\n' "$name" "$band" >>"$out"
  fi
done
echo >&2
rows=$(tail -n +2 "$out" | awk -F'\t' '$3 != "NA"' | wc -l)
tight=$(tail -n +2 "$out" | awk -F'\t' '$3 == "0"' | wc -l)
echo "| split | K | model | meshes | decoded watertight | boundary edges median | surface Chamfer-L1 median | surface Hausdorff median |"
echo "|---|---|---|---|---|---|---|---|"
printf '| %s | %s | %s | %s | %s (%s%%) | %s | %s | %s |\n' "$split" "$res" "$model effort $effort" "$rows" "$tight" \
  "$(awk -v a="$tight" -v b="$rows" 'BEGIN{printf "%.0f", b ? 100 * a / b : 0}')" \
  "$(tail -n +2 "$out" | awk -F'\t' '$3 != "NA" {print $3}' | median)" \
  "$(tail -n +2 "$out" | awk -F'\t' '$4 != "NA" {print $4}' | median)" \
  "$(tail -n +2 "$out" | awk -F'\t' '$5 != "NA" {print $5}' | median)"
without=$(tail -n +2 "$out" | awk -F'\t' '$7 != "NA"' | wc -l)
if [ "$without" -gt 0 ]; then
printf '| %s | %s | %s effort %s, the same files without decoder flags | %s | %s | %s | %s | %s |\n' "$split" "$res" "$model" "$effort" "$without" \
    "$(tail -n +2 "$out" | awk -F'\t' '$7 == "0"' | wc -l)" \
    "$(tail -n +2 "$out" | awk -F'\t' '$7 != "NA" {print $7}' | median)" \
    "$(tail -n +2 "$out" | awk -F'\t' '$8 != "NA" {print $8}' | median)" \
    "$(tail -n +2 "$out" | awk -F'\t' '$9 != "NA" {print $9}' | median)"
else
  echo "(not decoded without their decoder flags: the files are version 6 or later, which that rewrite does not handle)"
fi
if [ "$effort" -gt 0 ]; then
  echo "face rule set on $(tail -n +2 "$out" | awk -F'\t' '$6 == "1"' | wc -l) of $rows files, 6-corner completion on $(tail -n +2 "$out" | awk -F'\t' '$10 == "1"' | wc -l), island flip on $(tail -n +2 "$out" | awk -F'\t' '$12 == "1"' | wc -l)"
fi
bandtight=$(tail -n +2 "$out" | awk -F'\t' '$3 != "NA" && $11 == "0"' | wc -l)
echo "of the $bandtight meshes whose own band is watertight at K = $res: $(tail -n +2 "$out" | awk -F'\t' '$3 == "0" && $11 == "0"' | wc -l) decoded watertight ($(tail -n +2 "$out" | awk -F'\t' '$3 == "0" && $11 != "0"' | wc -l) more decoded watertight whose band is not)"
for c in 13 14; do
  v=$(tail -n +2 "$out" | awk -F'\t' -v c=$c '$c != "NA" {print $c}')
  [ -n "$v" ] || continue
  echo "true voxels kept at stride $((1 << (c - 13))): mean $(echo "$v" | awk '{s += $1} END {printf "%.2f", s / NR}')%, median $(echo "$v" | median)%, lowest $(echo "$v" | sort -g | head -1)% (goal >= 99%)"
done
