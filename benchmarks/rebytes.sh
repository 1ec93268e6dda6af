#!/usr/bin/env bash
# Re-makes the bytes of every sirvdb row of an rd.sh table with another binary, for a
# change of the file format that is lossless (the same latents, the same decoded surface:
# a new entropy coding or header), where a whole rd.sh run would only repeat the decodes
# and evaluations. Each row's mesh is compressed again with the row's model, K, rate and
# effort; its bytes change, everything else is kept (enc_s/dec_s stay the first run's).
# sirvdb:best rows take the bytes of the row they copy (when it was re-made). --check N
# decodes every N-th row too and evaluates it as rd.sh does: its surface Chamfer-L1 must
# be the table's exactly, or the script fails (the change was not lossless).
#
# usage: benchmarks/rebytes.sh --dir MESHDIR --in RD.tsv --out NEW.tsv [--sirvdb PATH]
#          [--check N] [--samples N] [--models "NAME ..."] [--model NAME=PATH ...]
#   --models: only the rows of these models (default: every sirvdb row)
#   --model NAME=PATH: the file of a model the table names by its basename (default: NAME
#   is a shipped model)
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
dir="" in="" out="" sirvdb="$root/build/sirvdb" check=0 samples=100000 only=""
declare -A path
while [ $# -gt 0 ]; do
  case $1 in
    --dir) dir=$2; shift 2 ;;
    --in) in=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    --check) check=$2; shift 2 ;;
    --samples) samples=$2; shift 2 ;;
    --models) only=$2; shift 2 ;;
    --model) path[${2%%=*}]=${2#*=}; shift 2 ;;
    -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
    *) echo "rebytes.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$dir" ] && [ -n "$in" ] && [ -n "$out" ] || { echo "rebytes.sh: --dir, --in and --out are needed (see --help)" >&2; exit 2; }
[ -x "$sirvdb" ] || { echo "rebytes.sh: no sirvdb binary at $sirvdb" >&2; exit 2; }
[ -f "$in" ] || { echo "rebytes.sh: no table $in" >&2; exit 2; }

t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
# the rows to re-make: mesh, codec, setting (K) of every sirvdb:MODEL[/rR][/eE] row
awk -F'\t' -v only=" $only " 'NR > 1 && $4 ~ /^sirvdb:/ && $4 != "sirvdb:best" {
    m = substr($4, 8); sub(/\/.*/, "", m)
    if (only == "  " || index(only, " " m " ")) print NR "\t" $1 "\t" $4 "\t" $5 "\t" $13 }' "$in" >"$t/todo"
total=$(wc -l <"$t/todo")
echo "rebytes.sh: $total rows of $in with $sirvdb" >&2
n=0 checked=0 start=$(date +%s)
: >"$t/bytes"
while IFS=$'\t' read -r line mesh codec k surf; do
  n=$((n + 1))
  label=${codec#sirvdb:}
  model=${label%%/*}
  opts=(--res "$k" --quiet)
  case $label in */r*) r=${label#*/r}; opts+=(--rate "${r%%/*}") ;; esac
  case $label in */e*) opts+=(--effort "${label##*/e}") ;; esac
  mfile=${path[$model]:-$model}
  "$sirvdb" compress "$dir/$mesh" "$t/s.sirz" --model "$mfile" "${opts[@]}" 2>"$t/err" ||
    { echo "rebytes.sh: $mesh $codec K=$k: $(tail -1 "$t/err")" >&2; exit 1; }
  printf '%s\t%s\n' "$line" "$(stat -c %s "$t/s.sirz")" >>"$t/bytes"
  if [ "$check" -gt 0 ] && [ $((n % check)) -eq 0 ]; then
    "$sirvdb" decompress "$t/s.sirz" "$t/s.ply" --model "$mfile" --quiet
    got=$("$sirvdb" eval "$dir/$mesh" "$t/s.ply" --samples "$samples" --json 2>/dev/null |
      awk -F': ' '/"surface_chamfer_l1"/ {v = $2; sub(/,$/, "", v); print v}')
    if ! awk -v a="$got" -v b="$surf" 'BEGIN {exit !(a == b || (a - b) ^ 2 <= 1e-18 * b * b)}'; then
      echo "rebytes.sh: $mesh $codec K=$k decodes to surface Chamfer-L1 $got, the table has $surf: not lossless" >&2
      exit 1
    fi
    checked=$((checked + 1))
  fi
  printf '\r[%d/%d] %s %s K=%s (%d s)    ' "$n" "$total" "$mesh" "$codec" "$k" $(($(date +%s) - start)) >&2
done <"$t/todo"
echo >&2
# new bytes by line; best rows (setting MODEL@K) take their source row's
awk -F'\t' -v OFS='\t' '
  FILENAME == ARGV[1] { nb[$1] = $2; next }
  FNR == 1 { print; next }
  { if (FNR in nb) { $6 = nb[FNR]; key[$1 SUBSEP substr($4, 8) "@" $5] = $6 }
    row[FNR] = $0; best[FNR] = ($4 == "sirvdb:best") }
  END {
    for (i = 2; i <= FNR; i++) {
      if (best[i]) { split(row[i], f, "\t"); k = f[1] SUBSEP f[5]
        if (k in key) f[6] = key[k]; s = f[1]; for (j = 2; j <= length(f); j++) s = s OFS f[j]; row[i] = s }
      print row[i]
    }
  }' "$t/bytes" "$in" >"$t/out.tsv"
mv "$t/out.tsv" "$out"
echo "rebytes.sh: $n rows re-made ($checked decoded and checked lossless) in $(($(date +%s) - start)) s -> $out" >&2
