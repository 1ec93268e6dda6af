#!/usr/bin/env bash
# Speed per stage of sirvdb against its peers, measured in the same run on the same
# machine, on meshes of different sizes at one K (default 256), median of --reps runs:
#   mesh -> SDF     sirvdb mesh2vdb            vs vdb_tool -mesh2ls (same voxel size)
#   SDF -> mesh     sirvdb vdb2mesh            vs vdb_tool -ls2mesh (the same .vdb)
#   encode          sirvdb compress mesh->.sirz vs draco_encoder -qp 11 -cl 10
#   decode          sirvdb decompress ->mesh    vs draco_decoder
# For each, the whole command's wall time, and for sirvdb the core stages as the tool
# reports them (SDF, encoder network, entropy coding; entropy decoding, decoder network).
# Ratios are ours / theirs (> 1: sirvdb is slower). Then the kernel checker's GFLOP/s
# table (checkkernels --bench) when --checkkernels PATH is given or found.
# usage: benchmarks/speed.sh [--res K] [--reps N] [--qp Q] [--model M] [--sirvdb PATH]
#          [--checkkernels PATH|none] [--out FILE.tsv] [MESH...]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
res=256
reps=5
qp=11
model=default
sirvdb="$root/build/sirvdb"
ck=""
out="$root/benchmarks/out/speed.tsv"
while [ $# -gt 0 ]; do
  case $1 in
    --res) res=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    --qp) qp=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    --checkkernels) ck=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "speed.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
t="$root/../shared/meshes/test"
meshes=("$@")
[ ${#meshes[@]} -gt 0 ] || meshes=("$t/cad__cgal-helmet.ply" "$t/humans__cgal-homer.ply" "$t/scanned__cgal-armadillo.ply")
for c in vdb_tool draco_encoder draco_decoder; do
  command -v $c >/dev/null || { echo "speed.sh: $c not installed (libopenvdb-tools, draco)" >&2; exit 1; }
done
if [ -z "$ck" ]; then
  for b in "$(dirname "$sirvdb")/tests/checkkernels" "$root/build/tests/checkkernels"; do
    [ -x "$b" ] && { ck=$b; break; }
  done
fi
mkdir -p "$(dirname "$out")"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
. "$root/benchmarks/common.sh"
wall() { awk -v a="$1" -v b="$2" 'BEGIN{print a - b}'; }
# stage NAME SECONDS: append one sample
stage() { echo "$2" >>"$tmp/s.$1"; }
secs() { sed -n "s/.*$1 \([0-9.]*\) s.*/\1/p" "$2" | head -1; }
printf 'mesh\tfaces\tvoxels\tstage\tmedian_s\treps\n' >"$out"
echo "uptime: $(uptime)"
echo
echo "| mesh | faces | voxels | stage | sirvdb s | peer | peer s | sirvdb / peer |"
echo "|---|---|---|---|---|---|---|---|"
for m in "${meshes[@]}"; do
  rm -f "$tmp"/s.*
  for r in $(seq "$reps"); do
    t0=$(now); "$sirvdb" mesh2vdb "$m" "$tmp/ours.vdb" --res "$res" >"$tmp/m2v.txt"; t1=$(now)
    stage m2v_wall "$(wall "$t1" "$t0")"; stage m2v_core "$(secs sdf "$tmp/m2v.txt")"
    vs=$(sed -n 's/.*voxel size \([0-9.e+-]*\).*/\1/p' "$tmp/m2v.txt")
    t0=$(now); vdb_tool -read "$m" -mesh2ls voxel="$vs" -write "$tmp/theirs.vdb" >"$tmp/vt.txt" 2>&1; t1=$(now)
    stage vtm2ls_wall "$(wall "$t1" "$t0")"
    vtsecs 'Mesh -> SDF' "$tmp/vt.txt" >>"$tmp/s.vtm2ls_core"
    t0=$(now); "$sirvdb" vdb2mesh "$tmp/ours.vdb" "$tmp/ours.obj" >"$tmp/v2m.txt"; t1=$(now)
    stage v2m_wall "$(wall "$t1" "$t0")"; stage v2m_core "$(secs 'marching cubes' "$tmp/v2m.txt")"
    t0=$(now); vdb_tool -read "$tmp/ours.vdb" -ls2mesh -write "$tmp/theirs.obj" >"$tmp/vt2.txt" 2>&1; t1=$(now)
    stage vtls2m_wall "$(wall "$t1" "$t0")"
    vtsecs 'SDF -> mesh' "$tmp/vt2.txt" >>"$tmp/s.vtls2m_core"
    t0=$(now); "$sirvdb" compress "$m" "$tmp/a.sirz" --res "$res" --model "$model" >"$tmp/c.txt" 2>&1; t1=$(now)
    stage enc_wall "$(wall "$t1" "$t0")"
    stage enc_net "$(secs encoder "$tmp/c.txt")"; stage enc_ent "$(secs 'entropy coding' "$tmp/c.txt")"
    stage enc_sdf "$(secs SDF "$tmp/c.txt")"; stage enc_setup "$(secs 'model and device' "$tmp/c.txt")"
    t0=$(now); "$sirvdb" decompress "$tmp/a.sirz" "$tmp/a.ply" --model "$model" >"$tmp/d.txt" 2>&1; t1=$(now)
    stage dec_wall "$(wall "$t1" "$t0")"
    stage dec_net "$(secs decoder "$tmp/d.txt")"; stage dec_ent "$(secs 'entropy decoding' "$tmp/d.txt")"
    stage dec_setup "$(secs 'model and device' "$tmp/d.txt")"
    t0=$(now); draco_encoder -i "$m" -o "$tmp/a.drc" -qp "$qp" -cl 10 >"$tmp/de.txt" 2>&1; t1=$(now)
    stage dracoenc_wall "$(wall "$t1" "$t0")"
    sed -n 's/.*(\([0-9]*\) ms to encode).*/\1/p' "$tmp/de.txt" | awk '{print $1/1000}' >>"$tmp/s.dracoenc_core"
    t0=$(now); draco_decoder -i "$tmp/a.drc" -o "$tmp/b.ply" >"$tmp/dd.txt" 2>&1; t1=$(now)
    stage dracodec_wall "$(wall "$t1" "$t0")"
    sed -n 's/.*(\([0-9]*\) ms to decode).*/\1/p' "$tmp/dd.txt" | awk '{print $1/1000}' >>"$tmp/s.dracodec_core"
  done
  faces=$(sed -n 's/.*: \([0-9]*\) faces.*/\1/p' "$tmp/m2v.txt")
  vox=$(sed -n 's/.* -> \([0-9]*\) voxels.*/\1/p' "$tmp/m2v.txt")
  name=$(basename "$m")
  for s in "$tmp"/s.*; do
    printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$faces" "$vox" "${s##*/s.}" "$(median <"$s")" "$reps" >>"$out"
  done
  M() { median <"$tmp/s.$1"; }
  line() { printf '| %s | %s | %s | %s | %.3f | %s | %.3f | %s |\n' "$name" "$faces" "$vox" "$1" "$2" "$3" "$4" "$(ratio "$2" "$4")"; }
  line "mesh2vdb (whole command)" "$(M m2v_wall)" "vdb_tool -mesh2ls" "$(M vtm2ls_wall)"
  line "mesh2vdb (SDF core)" "$(M m2v_core)" "vdb_tool Mesh -> SDF" "$(M vtm2ls_core)"
  line "vdb2mesh (whole command)" "$(M v2m_wall)" "vdb_tool -ls2mesh" "$(M vtls2m_wall)"
  line "vdb2mesh (marching cubes)" "$(M v2m_core)" "vdb_tool SDF -> mesh" "$(M vtls2m_core)"
  line "encode: compress mesh -> .sirz" "$(M enc_wall)" "draco_encoder -qp $qp" "$(M dracoenc_wall)"
  line "encode: network + entropy coding" "$(awk -v a="$(M enc_net)" -v b="$(M enc_ent)" 'BEGIN{print a+b}')" "draco encode (own timer, 1 ms steps)" "$(M dracoenc_core)"
  line "decode: decompress .sirz -> mesh" "$(M dec_wall)" "draco_decoder" "$(M dracodec_wall)"
  line "decode: entropy decoding + network" "$(awk -v a="$(M dec_net)" -v b="$(M dec_ent)" 'BEGIN{print a+b}')" "draco decode (own timer, 1 ms steps)" "$(M dracodec_core)"
  printf '| %s | | | (sirvdb stages: SDF %.3f s, model+device setup %.3f / %.3f s, encoder net %.3f s, entropy coding %.3f s, entropy decoding %.3f s, decoder net %.3f s; .sirz %s bytes, .drc %s bytes) | | | | |\n' \
    "$name" "$(M enc_sdf)" "$(M enc_setup)" "$(M dec_setup)" "$(M enc_net)" "$(M enc_ent)" "$(M dec_ent)" "$(M dec_net)" \
    "$(stat -c %s "$tmp/a.sirz")" "$(stat -c %s "$tmp/a.drc")"
done
echo
echo "(median of $reps runs; K = $res; model $model; device: $(sed -n 's/.*encoder [0-9.]* s (\([^)]*\)).*/\1/p' "$tmp/c.txt" | head -1))"
echo "uptime: $(uptime)"
if [ -n "$ck" ] && [ "$ck" != none ] && [ -x "$ck" ]; then
  echo
  echo "### Kernel checker: tests/checkkernels --bench"
  echo
  echo '```'
  "$ck" --bench 2>&1 | tail -n +1
  echo '```'
fi
