#!/usr/bin/env bash
# Rate control over a folder of meshes: `sirvdb compress --size B` for every budget and
# `--error E` for every target. One TSV row per (mesh, mode, goal): the K chosen, the file's
# bytes, the encodes tried, the wall time, and for --error the surface Chamfer-L1 of the
# decoded file against the mesh, measured again by `sirvdb eval` (not the encoder's own
# figure). Then per goal: files that meet it, and for budgets the median and largest
# shortfall below the budget (the issue's goal: every file fits, median within 10%).
# usage: benchmarks/ratecontrol.sh [--dir DIR] [--every N [--offset I]] [--sizes "4096 8192 16384 32768"]
#          [--errors "0.002 0.001"] [--effort N] [--rate R] [--sirvdb PATH] [--out FILE.tsv]
#        benchmarks/ratecontrol.sh --summarise FILE.tsv [--sizes ...] [--errors ...]
#   --summarise: only the tables, of a TSV this script wrote (say the parts of a split run joined)
#   --continue: --out's TSV is kept and only its meshes without a row for every goal are run
#               (their partial rows dropped), appending: a long run split over sessions
#   --every N --offset I: the I-th of every N meshes (I = 0..N-1; default 0), to split a run
#   --rate R: compress --rate R (a variable-rate model's rate fixed: the search is over K
#             alone; without it the rate fills what the K step leaves, compress --help)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir="$root/../shared/meshes/test"; every=1; offset=0; summarise=0; resume=0; sizes="4096 8192 16384 32768"; errors="0.002 0.001"; effort=0; rateopt=()
sirvdb="$root/build/sirvdb"; out="$root/benchmarks/out/ratecontrol.tsv"
while [ $# -gt 0 ]; do
  case $1 in
    --dir) dir=$2; shift 2 ;;
    --every) every=$2; shift 2 ;;
    --offset) offset=$2; shift 2 ;;
    --summarise) summarise=1; out=$2; shift 2 ;;
    --continue) resume=1; shift ;;
    --sizes) sizes=$2; shift 2 ;;
    --errors) errors=$2; shift 2 ;;
    --effort) effort=$2; shift 2 ;;
    --rate) rateopt=(--rate "$2"); shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "ratecontrol.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
. "$root/benchmarks/common.sh"
[ "$summarise" = 1 ] || [ -x "$sirvdb" ] || { echo "ratecontrol.sh: no sirvdb at $sirvdb" >&2; exit 1; }
mkdir -p "$(dirname "$out")"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
meshes=(); i=0
for m in "$dir"/*.ply "$dir"/*.obj "$dir"/*.off "$dir"/*.stl; do
  [ -e "$m" ] || continue
  [ $((i % every)) = "$offset" ] && meshes+=("$m"); i=$((i + 1))
done
if [ "$summarise" = 0 ]; then
ngoals=$(( $(echo $sizes | wc -w) + $(echo $errors | wc -w) ))
if [ "$resume" = 1 ] && [ -s "$out" ]; then # keep the meshes done, drop the rows of one half done
  done_list=$(tail -n +2 "$out" | cut -f1 | sort | uniq -c | awk -v g="$ngoals" '$1 == g {print $2}')
  { head -1 "$out"; tail -n +2 "$out" | awk -F'\t' -v d="$done_list" 'BEGIN {n = split(d, a, "\n"); for (i = 1; i <= n; i++) k[a[i]] = 1} $1 in k'; } >"$work/kept"
  cp "$work/kept" "$out"
  left=()
  for m in "${meshes[@]}"; do grep -qx -F "$(basename "$m")" <<<"$done_list" || left+=("$m"); done
  echo "ratecontrol.sh: $(( ${#meshes[@]} - ${#left[@]} )) meshes already in $out" >&2
  meshes=("${left[@]}")
else
printf 'mesh\tmode\tgoal\tK\tbytes\ttries\tseconds\tsurface_chamfer_l1\trate\n' >"$out"
fi
echo "ratecontrol.sh: ${#meshes[@]} meshes of $dir, budgets $sizes, errors $errors, effort $effort" >&2
n=0
for m in "${meshes[@]}"; do
  n=$((n + 1)); printf '\r[%d/%d] %s          ' "$n" "${#meshes[@]}" "$(basename "$m")" >&2
  for mode in size error; do
    goals=$sizes; [ $mode = size ] || goals=$errors
    for g in $goals; do
      t0=$(now)
      if "$sirvdb" compress "$m" "$work/f.sirz" --$mode "$g" --effort "$effort" "${rateopt[@]}" >"$work/c.txt" 2>&1; then
        t=$(awk -v a="$t0" -v b="$(now)" 'BEGIN{printf "%.2f", b - a}')
        K=$(sed -n 's/^rate control: K=\([0-9]*\),.*/\1/p' "$work/c.txt")
        r=$(sed -n 's/^rate control: K=[0-9]*, rate \([0-9.]*\),.*/\1/p' "$work/c.txt"); r=${r:-NA}
        tries=$(grep -c '^  rate control: K=' "$work/c.txt")
        e=NA
        if [ $mode = error ]; then
          "$sirvdb" decompress "$work/f.sirz" "$work/f.ply" --quiet
          e=$("$sirvdb" eval "$m" "$work/f.ply" --json | sed -n 's/.*"surface_chamfer_l1": \([0-9.e+-]*\).*/\1/p')
        fi
        printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$(basename "$m")" $mode "$g" "$K" "$(stat -c %s "$work/f.sirz")" "$tries" "$t" "$e" "$r" >>"$out"
      else
        printf '%s\t%s\t%s\tNA\tNA\tNA\tNA\tNA\tNA\n' "$(basename "$m")" $mode "$g" >>"$out"
        echo "ratecontrol.sh: $(basename "$m") --$mode $g: $(tail -1 "$work/c.txt")" >&2
      fi
    done
  done
done
echo >&2
fi
echo "| goal | meshes | met | median shortfall below budget | largest | median encodes | median s |"
echo "|---|---|---|---|---|---|---|"
for g in $sizes; do
  awk -F'\t' -v g="$g" '$2 == "size" && $3 == g' "$out" >"$work/rows"
  tot=$(wc -l <"$work/rows"); met=$(awk -F'\t' '$5 != "NA" && $5 <= $3' "$work/rows" | wc -l)
  short=$(awk -F'\t' '$5 != "NA" {print ($3 - $5) / $3}' "$work/rows" | median)
  worst=$(awk -F'\t' '$5 != "NA" {print ($3 - $5) / $3}' "$work/rows" | sort -g | tail -1)
  tr=$(awk -F'\t' '$6 != "NA" {print $6}' "$work/rows" | median); sec=$(awk -F'\t' '$7 != "NA" {print $7}' "$work/rows" | median)
  printf '| --size %s | %s | %s | %.1f%% | %.1f%% | %s | %s |\n' "$g" "$tot" "$met" "$(awk -v x="$short" 'BEGIN{print 100*x}')" "$(awk -v x="${worst:-nan}" 'BEGIN{print 100*x}')" "$tr" "$sec"
done
for g in $errors; do
  awk -F'\t' -v g="$g" '$2 == "error" && $3 == g' "$out" >"$work/rows"
  tot=$(wc -l <"$work/rows"); met=$(awk -F'\t' '$8 != "NA" && $8 <= $3' "$work/rows" | wc -l)
  rel=$(awk -F'\t' '$8 != "NA" {print $8 / $3}' "$work/rows" | median)
  tr=$(awk -F'\t' '$6 != "NA" {print $6}' "$work/rows" | median); sec=$(awk -F'\t' '$7 != "NA" {print $7}' "$work/rows" | median)
  printf '| --error %s | %s | %s | median error / target %s | | %s | %s |\n' "$g" "$tot" "$met" "$rel" "$tr" "$sec"
done
