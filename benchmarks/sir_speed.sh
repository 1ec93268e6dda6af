#!/usr/bin/env bash
# Speed of mesh2vdb and vdb2mesh against OpenVDB's vdb_tool, measured in the same run on
# the same machine: mesh -> level set at the same voxel size, and level set -> mesh on the
# same .vdb file. Prints, per mesh, the median over repetitions of the core stage (as
# each tool reports it) and of the whole command, and our time over theirs.
# Note: vdb_tool's band is 3 voxels each side (ours: one voxel diagonal, 1.73), and its
# mesh-to-level-set signs are wrong on open meshes; vdb2mesh runs on the same file.
# usage: benchmarks/sir_speed.sh [--res K] [--reps N] [--sirvdb PATH] [MESH...]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
res=256
reps=3
sirvdb="$root/build/sirvdb"
while [ $# -gt 0 ]; do
  case $1 in
    --res) res=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "sir_speed.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
t="$root/../shared/meshes/test"
h="$root/../shared/meshes/hires"
meshes=("$@")
[ ${#meshes[@]} -gt 0 ] || meshes=("$t/cad__cgal-helmet.ply" "$t/humans__cgal-homer.ply" "$t/scanned__cgal-armadillo.ply" "$(ls "$h"/*.ply | head -1)")
command -v vdb_tool >/dev/null || { echo "sir_speed.sh: vdb_tool not installed (libopenvdb-tools)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
. "$root/benchmarks/common.sh"
printf '%-34s %7s %9s | %-30s | %-30s\n' mesh faces voxels "mesh2vdb ours/vdb_tool: core, whole" "vdb2mesh ours/vdb_tool: core, whole"
for m in "${meshes[@]}"; do
  : >"$tmp/a"; : >"$tmp/b"; : >"$tmp/c"; : >"$tmp/d"; : >"$tmp/e"; : >"$tmp/f"; : >"$tmp/g"; : >"$tmp/h"
  for r in $(seq "$reps"); do
    t0=$(now); "$sirvdb" mesh2vdb "$m" "$tmp/ours.vdb" --res "$res" >"$tmp/m2v.txt"; t1=$(now)
    sed -n 's/.* sdf \([0-9.]*\) s.*/\1/p' "$tmp/m2v.txt" >>"$tmp/a"
    awk -v a="$t1" -v b="$t0" 'BEGIN{print a-b}' >>"$tmp/b"
    vs=$(sed -n 's/.*voxel size \([0-9.e+-]*\).*/\1/p' "$tmp/m2v.txt")
    t0=$(now); vdb_tool -read "$m" -mesh2ls voxel="$vs" -write "$tmp/theirs.vdb" >"$tmp/vt.txt" 2>&1; t1=$(now)
    vtsecs 'Mesh -> SDF' "$tmp/vt.txt" >>"$tmp/c"
    awk -v a="$t1" -v b="$t0" 'BEGIN{print a-b}' >>"$tmp/d"
    t0=$(now); "$sirvdb" vdb2mesh "$tmp/ours.vdb" "$tmp/ours.obj" >"$tmp/v2m.txt"; t1=$(now)
    sed -n 's/.* marching cubes \([0-9.]*\) s.*/\1/p' "$tmp/v2m.txt" >>"$tmp/e"
    awk -v a="$t1" -v b="$t0" 'BEGIN{print a-b}' >>"$tmp/f"
    t0=$(now); vdb_tool -read "$tmp/ours.vdb" -ls2mesh -write "$tmp/theirs.obj" >"$tmp/vt2.txt" 2>&1; t1=$(now)
    vtsecs 'SDF -> mesh' "$tmp/vt2.txt" >>"$tmp/g"
    awk -v a="$t1" -v b="$t0" 'BEGIN{print a-b}' >>"$tmp/h"
  done
  faces=$(sed -n 's/.*: \([0-9]*\) faces.*/\1/p' "$tmp/m2v.txt")
  vox=$(sed -n 's/.* -> \([0-9]*\) voxels.*/\1/p' "$tmp/m2v.txt")
  a=$(median <"$tmp/a"); b=$(median <"$tmp/b"); c=$(median <"$tmp/c"); d=$(median <"$tmp/d")
  e=$(median <"$tmp/e"); f=$(median <"$tmp/f"); g=$(median <"$tmp/g"); hh=$(median <"$tmp/h")
  printf '%-34s %7s %9s | %5.3f/%5.3f=%4s, %5.3f/%5.3f=%4s | %5.3f/%5.3f=%4s, %5.3f/%5.3f=%4s\n' \
    "$(basename "$m" | cut -c1-34)" "$faces" "$vox" "$a" "$c" "$(ratio "$a" "$c")" "$b" "$d" "$(ratio "$b" "$d")" \
    "$e" "$g" "$(ratio "$e" "$g")" "$f" "$hh" "$(ratio "$f" "$hh")"
done
