#!/usr/bin/env bash
# Sequences (issue "Sequences"): the test sequences of tests/seqgen.c made from the test
# split (a mesh bent, one twisted, one moving rigidly, and a level-set morph whose topology
# changes), each N frames of which every S-th is coded, at several K (and Draco qp), by:
#   seq-fit  sirvdb compress FRAMES OUT.sirs --fit-decoder (one grid, the decoder fitted)
#   seq      sirvdb compress FRAMES OUT.sirs (one grid, the shipped decoder)
#   frames   sirvdb compress of every frame alone (its own grid over its own box)
#   draco    draco_encoder -qp Q -cl 10 of every frame (a level set's frames: their meshes)
# One TSV row per (sequence, codec, setting): the bytes of all frames together, the mean
# surface Chamfer-L1 of the decoded frames against their inputs (`sirvdb eval`), the encode
# and decode seconds per frame. Then the BD-rate tables (benchmarks/bdrate.c; a sequence
# is a "mesh"), the decode time of a frame inside the sequence against the same frame
# decoded from its own file, random access (decompress --frame), and the peak memory of a
# sequence's compression against one a quarter as long.
#
# usage: benchmarks/sequences.sh [--frames N] [--every S] [--res "96 128 176"] [--qp "8 10 12"]
#          [--samples N] [--seqs "lionbend mantwist humanrigid morph"] [--codecs "seq seq-fit frames draco"]
#          [--out FILE.tsv] [--append]   (--append: add rows to FILE.tsv, e.g. one codec rerun)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
meshes=${SIRVDB_MESHES:-$root/../shared/meshes}
build=${SIRVDB_BUILD:-$root/build} # SIRVDB_BUILD: a copy of the binaries, to keep building meanwhile
frames=120 every=5 res="96 128 176" qp="8 10 12" samples=20000 out="$root/benchmarks/out/sequences.tsv"
seqs="lionbend mantwist humanrigid morph"
codecs="seq seq-fit frames draco" append=0
while [ $# -gt 0 ]; do
  case $1 in
    --frames) frames=$2; shift 2 ;;
    --every) every=$2; shift 2 ;;
    --res) res=$2; shift 2 ;;
    --qp) qp=$2; shift 2 ;;
    --samples) samples=$2; shift 2 ;;
    --seqs) seqs=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --codecs) codecs=$2; shift 2 ;;
    --append) append=1; shift ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "sequences.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
sirvdb=$build/sirvdb seqgen=$build/tests/seqgen bdrate=$build/benchmarks/bdrate
for x in "$sirvdb" "$seqgen" "$bdrate"; do [ -x "$x" ] || { echo "sequences.sh: $x not built" >&2; exit 1; }; done
has() { [[ " $codecs " == *" $1 "* ]]; }
has_draco=0; has draco && has_draco=1
if [ $has_draco = 1 ] && ! command -v draco_encoder >/dev/null; then has_draco=0; echo "sequences.sh: no draco_encoder: Draco skipped" >&2; fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$(dirname "$out")"
[ $append = 1 ] && [ -s "$out" ] || printf 'mesh\tcategory\tfaces\tcodec\tsetting\tbytes\tenc_s\tdec_s\tsurface_chamfer_l1\n' >"$out"
now() { date +%s.%N; }
# the mean surface Chamfer-L1 of decoded frames $2/NAME against the inputs listed in $1
mean_error() {
  local list=$1 dec=$2 sum=0 n=0 e
  while read -r num ref; do
    e=$("$sirvdb" eval "$ref" "$dec/$num.ply" --samples "$samples" --json |
        sed -n 's/.*"surface_chamfer_l1": *\([0-9.e+-]*\).*/\1/p')
    sum=$(awk -v a="$sum" -v b="$e" 'BEGIN {print a + b}'); n=$((n + 1))
  done <"$list"
  awk -v a="$sum" -v n="$n" 'BEGIN {printf "%.6g", a / n}'
}
row() { printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$@" >>"$out"; }
timing="$work/timing.txt"; : >"$timing"

for s in $seqs; do
  d=$work/$s; mkdir -p "$d/all" "$d/in" "$d/mesh"
  case $s in
    lionbend) "$seqgen" bend "$meshes/test/animals__cgal-lion.ply" "$d/all" f "$frames" ;;
    mantwist) "$seqgen" twist "$meshes/test/humans__cgal-man.ply" "$d/all" f "$frames" ;;
    humanrigid) "$seqgen" rigid "$meshes/test/humans__assimp-human_blend.ply" "$d/all" f "$frames" ;;
    morph) "$seqgen" morph "$d/all" f "$frames" 40 ;;
    *) echo "sequences.sh: unknown sequence $s" >&2; exit 2 ;;
  esac
  ext=ply; [ $s = morph ] && ext=vdb
  # every S-th frame, linked with its number; the references (a level set's: its mesh)
  : >"$d/list"
  for ((i = 1; i <= frames; i += every)); do
    n=$(printf '%04d' $i)
    ln -s "$d/all/f.$n.$ext" "$d/in/f.$n.$ext"
    if [ $ext = vdb ]; then "$sirvdb" vdb2mesh "$d/all/f.$n.vdb" "$d/mesh/f.$n.ply" >/dev/null; else ln -s "$d/all/f.$n.ply" "$d/mesh/f.$n.ply"; fi
    echo "$n $d/mesh/f.$n.ply" >>"$d/list"
  done
  nf=$(wc -l <"$d/list")
  faces=$("$sirvdb" info "$d/mesh/f.0001.ply" | sed -n 's/^ *faces *\([0-9]*\).*/\1/p' | head -1)
  for K in $res; do
    for codec in seq seq-fit; do
      has $codec || continue
      flag=(); [ $codec = seq-fit ] && flag=(--fit-decoder)
      rm -rf "$d/dec"; mkdir -p "$d/dec"
      t0=$(now); "$sirvdb" compress "$d/in" "$d/s.sirs" --res "$K" "${flag[@]}" --quiet; t1=$(now)
      "$sirvdb" decompress "$d/s.sirs" "$d/dec/%04d.ply" >"$d/dlog"; t2=$(now)
      bytes=$(stat -c %s "$d/s.sirs")
      row "$s" "$s" "$faces" "$codec" "$K" "$bytes" "$(awk -v a="$t0" -v b="$t1" -v n="$nf" 'BEGIN {printf "%.3f", (b - a) / n}')" \
        "$(awk -v a="$t1" -v b="$t2" -v n="$nf" 'BEGIN {printf "%.3f", (b - a) / n}')" "$(mean_error "$d/list" "$d/dec")"
      mid=$(sed -n "$(( (nf + 1) / 2 ))p" "$d/list" | cut -d' ' -f1)
      if [ $codec = seq ] && [ "$K" = "$(echo $res | cut -d' ' -f1)" ]; then
        # random access and the decode of one frame inside the sequence against alone
        ta=$(now); "$sirvdb" decompress "$d/s.sirs" "$d/one.ply" --frame $((10#$mid)) --quiet; tb=$(now)
        "$sirvdb" compress "$d/in/f.$mid.$ext" "$d/one.sirz" --res "$K" --quiet
        tc=$(now); "$sirvdb" decompress "$d/one.sirz" "$d/one2.ply" --quiet; td=$(now)
        in_seq=$(sed -n "s/.*frame $((10#$mid)) -> .*(decode \([0-9.]*\) s.*/\1/p" "$d/dlog")
        alone=$("$sirvdb" decompress "$d/one.sirz" "$d/one3.ply" | sed -n 's/.*decoder \([0-9.]*\) s.*/\1/p')
        echo "$s K=$K: frame $mid decoded inside the sequence ${in_seq} s (entropy + decoder) vs its own file's decoder ${alone} s;" \
             "random access: decompress --frame $((10#$mid)) $(awk -v a="$ta" -v b="$tb" 'BEGIN {printf "%.2f", b - a}') s wall" \
             "vs decompress of the frame's own .sirz $(awk -v a="$tc" -v b="$td" 'BEGIN {printf "%.2f", b - a}') s" >>"$timing"
        # peak memory: the whole sequence against its first quarter
        q=$(( (nf + 3) / 4 )); mkdir -p "$d/quarter"
        for f in $(ls "$d/in" | head -$q); do ln -sf "$d/in/$f" "$d/quarter/$f"; done
        rss_all=$( { /usr/bin/time -f %M "$sirvdb" compress "$d/in" "$d/m1.sirs" --res "$K" --quiet; } 2>&1 | tail -1)
        rss_q=$( { /usr/bin/time -f %M "$sirvdb" compress "$d/quarter" "$d/m2.sirs" --res "$K" --quiet; } 2>&1 | tail -1)
        echo "$s K=$K: peak RSS of compress, $nf frames ${rss_all} KB vs $q frames ${rss_q} KB" >>"$timing"
      fi
    done
    # every frame alone
    has frames || continue
    rm -rf "$d/dec"; mkdir -p "$d/dec"; sum=0; te=0; td=0
    while read -r num ref; do
      t0=$(now); "$sirvdb" compress "$d/in/f.$num.$ext" "$d/x.sirz" --res "$K" --quiet; t1=$(now)
      "$sirvdb" decompress "$d/x.sirz" "$d/dec/$num.ply" --quiet; t2=$(now)
      sum=$((sum + $(stat -c %s "$d/x.sirz")))
      te=$(awk -v s="$te" -v a="$t0" -v b="$t1" 'BEGIN {print s + b - a}'); td=$(awk -v s="$td" -v a="$t1" -v b="$t2" 'BEGIN {print s + b - a}')
    done <"$d/list"
    row "$s" "$s" "$faces" frames "$K" "$sum" "$(awk -v a="$te" -v n="$nf" 'BEGIN {printf "%.3f", a / n}')" \
      "$(awk -v a="$td" -v n="$nf" 'BEGIN {printf "%.3f", a / n}')" "$(mean_error "$d/list" "$d/dec")"
  done
  if [ $has_draco = 1 ]; then
    for Q in $qp; do
      rm -rf "$d/dec"; mkdir -p "$d/dec"; sum=0
      while read -r num ref; do
        draco_encoder -i "$ref" -o "$d/x.drc" -qp "$Q" -cl 10 >/dev/null 2>&1
        draco_decoder -i "$d/x.drc" -o "$d/dec/$num.ply" >/dev/null 2>&1
        sum=$((sum + $(stat -c %s "$d/x.drc")))
      done <"$d/list"
      row "$s" "$s" "$faces" draco "$Q" "$sum" - - "$(mean_error "$d/list" "$d/dec")"
    done
  fi
  echo "sequences.sh: $s done ($nf frames)" >&2
done

echo "## rows ($out)"; column -t -s $'\t' "$out"; echo
echo "## BD-rate, surface Chamfer-L1 (a sequence = a mesh; negative: fewer bytes than the peer)"
"$bdrate" bd "$out" --metric surface_chamfer_l1 --test seq-fit --per-mesh; echo
"$bdrate" bd "$out" --metric surface_chamfer_l1 --test seq --per-mesh; echo
echo "## decode, random access, memory"; cat "$timing"
