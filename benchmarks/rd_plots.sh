#!/usr/bin/env bash
# Plots of a benchmarks/rd.sh table through gnuplot (PNG, pngcairo):
#   rd_categories.png  median bytes (log) against median surface Chamfer-L1 (log) per codec
#                      and setting: all meshes, then one panel per category
#   rd_paper.png       the same for all meshes against the paper protocol's Chamfer-L1
#                      (the dashed line is the median sampling floor)
#   rd_meshes.png      single meshes (--meshes, default three of different sizes)
#   strip.png          (--strip MESH) one mesh decoded by sirvdb at three K next to Draco
#                      at the nearest sizes, rendered by vdb_tool -render (level sets;
#                      Draco's mesh is turned into one by sirvdb mesh2vdb --res 512)
# usage: benchmarks/rd_plots.sh [--tsv rd.tsv] [--outdir DIR] [--bdrate PATH] [--sirvdb PATH]
#          [--meshes "a.ply b.ply c.ply"] [--strip MESH] [--strip-res "128 256 512"] [--model M]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tsv="$root/benchmarks/out/rd.tsv"
outdir="$root/benchmarks/out"
bdrate=""
sirvdb="$root/build/sirvdb"
meshes=""
strip=""
strip_res="128 256 512"
model=default
while [ $# -gt 0 ]; do
  case $1 in
    --tsv) tsv=$2; shift 2 ;;
    --outdir) outdir=$2; shift 2 ;;
    --bdrate) bdrate=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    --meshes) meshes=$2; shift 2 ;;
    --strip) strip=$2; shift 2 ;;
    --strip-res) strip_res=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "rd_plots.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
command -v gnuplot >/dev/null || { echo "rd_plots.sh: gnuplot not installed (apt-get install gnuplot-nox); no plots" >&2; exit 0; }
if [ -z "$bdrate" ]; then
  for b in "$root/build/benchmarks/bdrate" "$root/build-rd/benchmarks/bdrate"; do [ -x "$b" ] && { bdrate=$b; break; }; done
fi
[ -x "$bdrate" ] || { echo "rd_plots.sh: no bdrate binary (--bdrate)" >&2; exit 1; }
mkdir -p "$outdir"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# per (group, codec) data files: bytes cd_surface cd_paper setting, by setting
# $1: --by value, $2: prefix
curves() {
  "$bdrate" curves "$tsv" --by "$1" | tail -n +2 | sort -t$'\t' -k1,1 -k2,2 -k3,3g | while IFS=$'\t' read -r g c s n b cs cp; do
    [ "$c" = floor ] && continue
    f="$tmp/$2.$(echo "$g" | tr -c 'A-Za-z0-9_.\n-' _).$(echo "$c" | tr -c 'A-Za-z0-9_.\n-' _).dat"
    echo "$b $cs $cp $s" >>"$f"
  done
}
codecs=$(tail -n +2 "$tsv" | cut -f4 | grep -v '^floor$' | sort -u)
style() { # a fixed colour, point type and dash per codec: the sirvdb models differ in all three
  case $1 in
    sirvdb:low) echo "lc rgb '#ff9896' pt 6 dt 2" ;;
    sirvdb:high) echo "lc rgb '#8c1a1a' pt 4 dt 4" ;;
    sirvdb:medium-1) echo "lc rgb '#e8685f' pt 12 dt 3" ;; # the default before medium
    sirvdb:vr2) echo "lc rgb '#6a3d9a' pt 8 dt 1" ;; # the variable-rate default since 2026-12-20
    sirvdb:best) echo "lc rgb '#000000' pt 3 dt 1" ;;
    sirvdb:*/r*) # the rows of a variable-rate model: purple, darker for higher rates
      local r=${1##*/r}; r=${r%%.*}
      case $r in 0|1) echo "lc rgb '#c5b0d5' pt 8 dt 1" ;; 2|3) echo "lc rgb '#9467bd' pt 8 dt 1" ;;
        4|5) echo "lc rgb '#6a3d9a' pt 8 dt 1" ;; *) echo "lc rgb '#3f007d' pt 8 dt 1" ;; esac ;;
    sirvdb*) echo "lc rgb '#d62728' pt 7" ;;
    draco) echo "lc rgb '#1f77b4' pt 5" ;;
    vdb) echo "lc rgb '#2ca02c' pt 9" ;;
    vdb-half) echo "lc rgb '#98df8a' pt 11" ;;
    nvdb) echo "lc rgb '#ff7f0e' pt 13" ;;
    *) echo "lc rgb '#7f7f7f' pt 1" ;;
  esac
}
# panel PREFIX GROUP TITLE YCOL YLABEL [FLOOR]
panel() {
  local plots="" c f
  for c in $codecs; do
    f="$tmp/$1.$(echo "$2" | tr -c 'A-Za-z0-9_.\n-' _).$(echo "$c" | tr -c 'A-Za-z0-9_.\n-' _).dat"
    [ -s "$f" ] || continue
    [ -z "$plots" ] || plots+=", "
    plots+="'$f' using 1:$4 with linespoints lw 1.5 ps 0.8 $(style "$c") title '$c'"
  done
  [ -z "${6:-}" ] || plots+=", $6 with lines dt 2 lc rgb '#555555' title 'sampling floor'"
  [ -n "$plots" ] || plots="NaN notitle"
  cat <<EOF
set title "$3" noenhanced
set xlabel "bytes"
set ylabel "$5"
plot $plots
EOF
}
# the key goes under each panel (inside, it hid the vdb and nvdb curves); distances are in
# the units of `sirvdb eval`: the reference's largest bounding-box side is 1.99
common='set logscale xy; set format x "10^{%L}"; set format y "10^{%L}"; set grid; set key below maxrows 4 font ",7" noenhanced;'

curves category cat
curves all all
groups=$("$bdrate" curves "$tsv" --by category | tail -n +2 | cut -f1 | sort -u)
ng=$(( $(echo "$groups" | wc -w) + 1 ))
cols=4; rows=$(( (ng + cols - 1) / cols ))
{
  echo "set terminal pngcairo size $((cols * 340)),$((rows * 380)) font ',9'"
  echo "set output '$outdir/rd_categories.png'"
  echo "$common"
  echo "set multiplot layout $rows,$cols title 'median over meshes: bytes vs surface Chamfer-L1 (floor-free; normalised: largest bbox side of the mesh = 1.99)'"
  panel all all "all meshes ($(tail -n +2 "$tsv" | cut -f1 | sort -u | wc -l))" 2 "surface Chamfer-L1 (normalised)"
  for g in $groups; do
    n=$(awk -F'\t' -v g="$g" 'NR > 1 && $2 == g {print $1}' "$tsv" | sort -u | wc -l)
    panel cat "$g" "$g ($n)" 2 "surface Chamfer-L1 (normalised)"
  done
  echo "unset multiplot"
} >"$tmp/cat.gp"
gnuplot "$tmp/cat.gp"

floor=$(awk -F'\t' 'NR > 1 && $4 == "floor" {print $9}' "$tsv" | sort -g | awk '{a[NR]=$1} END{if (NR) print (NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2}')
{
  echo "set terminal pngcairo size 560,480 font ',9'"
  echo "set output '$outdir/rd_paper.png'"
  echo "$common"
  echo 'set ytics 2; set format y "%.1t{/Symbol \264}10^{%T}"' # a labelled tick per factor 2 (the range is narrow)
  panel all all "all meshes: paper protocol (100k samples)" 3 "paper Chamfer-L1 (normalised)" "$floor"
} >"$tmp/paper.gp"
gnuplot "$tmp/paper.gp"

# single meshes
if [ -z "$meshes" ]; then
  meshes=$(tail -n +2 "$tsv" | awk -F'\t' '$4 == "floor" {print $3, $1}' | sort -n | awk '{a[NR]=$2} END{if (NR) print a[1 + int((NR-1)/6)], a[1 + int((NR-1)/2)], a[NR]}')
fi
curves mesh mesh
{
  echo "set terminal pngcairo size 1140,440 font ',9'"
  echo "set output '$outdir/rd_meshes.png'"
  echo "$common"
  echo "set multiplot layout 1,3 title 'single meshes: bytes vs surface Chamfer-L1'"
  for m in $meshes; do
    f=$(awk -F'\t' -v m="$m" '$1 == m {print $3; exit}' "$tsv")
    panel mesh "$m" "${m%.*} ($f faces)" 2 "surface Chamfer-L1 (normalised)"
  done
  echo "unset multiplot"
} >"$tmp/mesh.gp"
gnuplot "$tmp/mesh.gp"
echo "rd_plots.sh: $outdir/rd_categories.png $outdir/rd_paper.png $outdir/rd_meshes.png" >&2

# the picture strip
[ -n "$strip" ] || exit 0
[ -x "$sirvdb" ] || { echo "rd_plots.sh: no sirvdb at $sirvdb; no strip" >&2; exit 0; }
command -v vdb_tool >/dev/null || { echo "rd_plots.sh: no vdb_tool; no strip" >&2; exit 0; }
# every panel framed alike on the mesh's bounding box: an orthographic camera on +z whose
# frame is the box's largest side plus 10% (a perspective camera left the subject tiny)
read -r bx0 by0 bz0 < <("$sirvdb" info "$strip" | sed -n 's/^ *bbox min *//p')
read -r bx1 by1 bz1 < <("$sirvdb" info "$strip" | sed -n 's/^ *bbox max *//p')
cam=$(awk -v a="$bx0" -v b="$by0" -v c="$bz0" -v d="$bx1" -v e="$by1" -v f="$bz1" 'BEGIN {
  s = d - a; if (e - b > s) s = e - b; if (f - c > s) s = f - c
  printf "frame=%.6g translate=(%.6g,%.6g,%.6g)", 1.1 * s, (a + d) / 2, (b + e) / 2, f + 3 * s }')
render() { # in.vdb out.png
  vdb_tool -read "$1" -render files="$2" image=360x360 camera=ortho $cam >/dev/null 2>&1
}
labels=()
imgs=()
sizes=()
for k in $strip_res; do
  "$sirvdb" compress "$strip" "$tmp/s$k.sirz" --res "$k" --model "$model" >/dev/null 2>&1
  "$sirvdb" decompress "$tmp/s$k.sirz" "$tmp/s$k.vdb" --model "$model" >/dev/null 2>&1
  render "$tmp/s$k.vdb" "$tmp/s$k.png"
  b=$(stat -c %s "$tmp/s$k.sirz")
  sizes+=("$b"); imgs+=("$tmp/s$k.png"); labels+=("sirvdb:$(basename "${model%.snc}") K=$k, $b bytes")
done
# Draco at the nearest sizes (log bytes); if all land on one qp, spread over 7 / 9 / 11
for q in 6 7 8 9 10 11 12 13 14; do draco_encoder -i "$strip" -o "$tmp/q$q.drc" -qp "$q" -cl 10 >/dev/null 2>&1; done
pick=()
for b in "${sizes[@]}"; do
  best=""; bd=1e30
  for q in 6 7 8 9 10 11 12 13 14; do
    d=$(awk -v a="$b" -v c="$(stat -c %s "$tmp/q$q.drc")" 'BEGIN{x = log(a / c); print (x < 0) ? -x : x}')
    if awk -v d="$d" -v e="$bd" 'BEGIN{exit !(d < e)}'; then best=$q; bd=$d; fi
  done
  pick+=("$best")
done
note=""
if [ "$(printf '%s\n' "${pick[@]}" | sort -u | wc -l)" = 1 ]; then pick=(7 9 11); note=" (no Draco setting comes near the sirvdb sizes: qp 7, 9, 11 shown)"
else # no setting twice: a repeat moves to the next finer qp not shown yet, and where
  # there is none (the finest, qp 14, already shown) the earlier one moves coarser
  for i in "${!pick[@]}"; do
    for j in $(seq 0 $((i - 1))); do
      while [ "${pick[$i]}" = "${pick[$j]}" ] && [ "${pick[$i]}" -lt 14 ]; do pick[$i]=$((pick[$i] + 1)); done
    done
  done
  for ((i = ${#pick[@]} - 2; i >= 0; i--)); do
    for ((j = ${#pick[@]} - 1; j > i; j--)); do
      while [ "${pick[$i]}" -ge "${pick[$j]}" ] && [ "${pick[$i]}" -gt 6 ]; do pick[$i]=$((pick[$i] - 1)); done
    done
  done
fi
for q in "${pick[@]}"; do
  draco_decoder -i "$tmp/q$q.drc" -o "$tmp/q$q.ply" >/dev/null 2>&1
  "$sirvdb" mesh2vdb "$tmp/q$q.ply" "$tmp/q$q.vdb" --res 512 >/dev/null 2>&1
  render "$tmp/q$q.vdb" "$tmp/q$q.png"
  imgs+=("$tmp/q$q.png"); labels+=("draco qp=$q, $(stat -c %s "$tmp/q$q.drc") bytes")
done
n=${#imgs[@]}
{
  echo "set terminal pngcairo size $((n / 2 * 370)),800 font ',9'"
  echo "set output '$outdir/strip.png'"
  echo "set multiplot layout 2,$((n / 2)) title '$(basename "$strip"): top sirvdb (its decoded level set), bottom Draco (its decoded mesh, made a level set by mesh2vdb --res 512 to be rendered alike)$note' noenhanced"
  echo "unset border; unset tics; unset key; set size ratio -1"
  for i in $(seq 0 $((n - 1))); do
    echo "set title '${labels[$i]}' noenhanced"
    echo "plot '${imgs[$i]}' binary filetype=png with rgbimage"
  done
  echo "unset multiplot"
} >"$tmp/strip.gp"
gnuplot "$tmp/strip.gp"
echo "rd_plots.sh: $outdir/strip.png" >&2
