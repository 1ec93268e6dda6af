#!/usr/bin/env bash
# Two sirvdb binaries against each other and Draco, whole commands, in one run: for each
# mesh, `compress` and `decompress` by the old and the new binary and draco_encoder /
# draco_decoder (-qp 11 -cl 10) are timed in turn, --reps rounds, interleaved so load
# drifts hit every one alike; the medians and the ratios new/old and new/Draco are
# printed as a Markdown table. The decoded meshes of old and new (from the new binary's
# .sirz) must be byte-identical unless --differ is given (a change meant to alter the
# output): the script stops otherwise.
# usage: benchmarks/versus.sh OLD NEW [--res K] [--reps N] [--differ] [MESH...]
#   (meshes default to helmet, homer and armadillo of the test split)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 2 ] || { sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 2; }
old=$1 new=$2
shift 2
res=256 reps=5 differ=0
while [ $# -gt 0 ]; do
  case $1 in
    --res) res=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    --differ) differ=1; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "versus.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
t="$root/../shared/meshes/test"
meshes=("$@")
[ ${#meshes[@]} -gt 0 ] || meshes=("$t/cad__cgal-helmet.ply" "$t/humans__cgal-homer.ply" "$t/scanned__cgal-armadillo.ply")
draco=1
command -v draco_encoder > /dev/null && command -v draco_decoder > /dev/null || draco=0
w=$(mktemp -d)
trap 'rm -rf "$w"' EXIT

# the wall time of one command in seconds (its output discarded)
secs() {
  local t0 t1
  t0=$(date +%s.%N)
  "$@" > /dev/null 2>&1 || { echo "versus.sh: failed: $*" >&2; exit 1; }
  t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc -l
}
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

echo "| mesh | command | old s | new s | new/old | Draco s | new/Draco |"
echo "|---|---|---|---|---|---|---|"
for m in "${meshes[@]}"; do
  name=$(basename "$m" .ply)
  # warm-up: each binary once (PoCL's and our program caches, the page cache)
  "$old" compress "$m" "$w/o.sirz" --res "$res" --quiet
  "$new" compress "$m" "$w/n.sirz" --res "$res" --quiet
  "$old" decompress "$w/n.sirz" "$w/o.ply" --quiet
  "$new" decompress "$w/n.sirz" "$w/n.ply" --quiet
  if [ $differ = 0 ] && ! cmp -s "$w/o.ply" "$w/n.ply"; then
    echo "versus.sh: $name: old and new decode the same file differently (--differ if meant)" >&2
    exit 1
  fi
  [ $draco = 1 ] && draco_encoder -i "$m" -o "$w/d.drc" -qp 11 -cl 10 > /dev/null
  : > "$w/times"
  for r in $(seq "$reps"); do
    for b in old new; do
      bin=$old; [ $b = new ] && bin=$new
      echo "$b compress $(secs "$bin" compress "$m" "$w/$b.sirz" --res "$res" --quiet)" >> "$w/times"
      echo "$b decompress $(secs "$bin" decompress "$w/n.sirz" "$w/$b.ply" --quiet)" >> "$w/times"
    done
    if [ $draco = 1 ]; then
      echo "draco compress $(secs draco_encoder -i "$m" -o "$w/d.drc" -qp 11 -cl 10)" >> "$w/times"
      echo "draco decompress $(secs draco_decoder -i "$w/d.drc" -o "$w/d.ply")" >> "$w/times"
    fi
  done
  for c in compress decompress; do
    o=$(awk -v c=$c '$1 == "old" && $2 == c {print $3}' "$w/times" | median)
    n=$(awk -v c=$c '$1 == "new" && $2 == c {print $3}' "$w/times" | median)
    if [ $draco = 1 ]; then
      d=$(awk -v c=$c '$1 == "draco" && $2 == c {print $3}' "$w/times" | median)
      printf "| %s | %s | %.3f | %.3f | %.2f | %.3f | %.1f |\n" "$name" $c "$o" "$n" "$(echo "$n / $o" | bc -l)" \
        "$d" "$(echo "$n / $d" | bc -l)"
    else
      printf "| %s | %s | %.3f | %.3f | %.2f | - | - |\n" "$name" $c "$o" "$n" "$(echo "$n / $o" | bc -l)"
    fi
  done
done
echo
echo "K = $res, median of $reps, $(nproc) cores, load before the last mesh's runs: $(cut -d' ' -f1-3 /proc/loadavg)"
