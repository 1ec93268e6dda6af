#!/usr/bin/env bash
# Watertight in, watertight out? Every watertight mesh of a split (manifest.tsv) is
# compressed at K with a model, decoded to a mesh, and measured: the decoded mesh's
# boundary edges (`sirvdb info`: 0 means watertight), its surface Chamfer-L1 and
# Hausdorff against the input (`sirvdb eval`, 100,000 samples). One TSV row per mesh,
# then the summary issue 12 asks for: meshes decoded watertight (goal: 90%), boundary
# edges median, surface Hausdorff median (goal <= 0.02).
# usage: benchmarks/watertight.sh [--split test] [--res 256] [--model M] [--sirvdb PATH] [--out FILE.tsv]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
split=test; res=256; model=default; sirvdb="$root/build/sirvdb"; out="$root/benchmarks/out/watertight.tsv"
while [ $# -gt 0 ]; do
  case $1 in
    --split) split=$2; shift 2 ;;
    --res) res=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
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
echo "watertight.sh: ${#files[@]} watertight meshes of $split, K = $res, model $model" >&2
printf 'mesh\tbytes\tboundary_edges\tsurface_chamfer_l1\tsurface_hausdorff\n' >"$out"
n=0
for f in "${files[@]}"; do
  n=$((n + 1)); m="$meshes/$f"; name=$(basename "$f" .ply)
  printf '\r[%d/%d] %s          ' "$n" "${#files[@]}" "$name" >&2
  if "$sirvdb" compress "$m" "$work/c.sirz" --res "$res" --model "$model" --quiet &&
     "$sirvdb" decompress "$work/c.sirz" "$work/d.ply" --quiet; then
    be=$("$sirvdb" info "$work/d.ply" | awk '$1 == "boundary" && $2 == "edges" {print $3}')
    j=$("$sirvdb" eval "$m" "$work/d.ply" --json)
    cd_=$(echo "$j" | sed -n 's/.*"surface_chamfer_l1": \([0-9.e+-]*\).*/\1/p')
    hd=$(echo "$j" | sed -n 's/.*"surface_hausdorff": \([0-9.e+-]*\).*/\1/p')
    printf '%s\t%s\t%s\t%s\t%s\n' "$name" "$(stat -c %s "$work/c.sirz")" "$be" "$cd_" "$hd" >>"$out"
  else
    printf '%s\tNA\tNA\tNA\tNA\n' "$name" >>"$out"
  fi
done
echo >&2
rows=$(tail -n +2 "$out" | awk -F'\t' '$3 != "NA"' | wc -l)
tight=$(tail -n +2 "$out" | awk -F'\t' '$3 == "0"' | wc -l)
echo "| split | K | model | meshes | decoded watertight | boundary edges median | surface Chamfer-L1 median | surface Hausdorff median |"
echo "|---|---|---|---|---|---|---|---|"
printf '| %s | %s | %s | %s | %s (%s%%) | %s | %s | %s |\n' "$split" "$res" "$model" "$rows" "$tight" \
  "$(awk -v a="$tight" -v b="$rows" 'BEGIN{printf "%.0f", b ? 100 * a / b : 0}')" \
  "$(tail -n +2 "$out" | awk -F'\t' '$3 != "NA" {print $3}' | median)" \
  "$(tail -n +2 "$out" | awk -F'\t' '$4 != "NA" {print $4}' | median)" \
  "$(tail -n +2 "$out" | awk -F'\t' '$5 != "NA" {print $5}' | median)"
