#!/usr/bin/env bash
# Interop with Blender (Debian's 3.4, headless): a decoded level set written as VFX tools
# expect it (decompress --half-width 3 --grid-name density) imports as a Volume and the
# Volume to Mesh modifier meshes it: its vertex count within 3% of our own decoded mesh's
# and equal to vdb_tool -ls2mesh's (the same OpenVDB mesher); the default grid name works
# when passed, and a wrong one gives no mesh.
# usage: blender_interop.sh SIRVDB MESH BLENDER
set -uo pipefail
sirvdb=$1; ref=$2; blender=$3
here=$(cd "$(dirname "$0")" && pwd)
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
fails=0
ok() { echo "ok: $1"; }
bad() { echo "FAIL: $1"; fails=$((fails + 1)); }
verts() { "$blender" -b --factory-startup --python "$here/blender_volume_to_mesh.py" -- "$1" "$2" 2>&1 | tee "$dir/bl.txt" | sed -n 's/^VERTS \([0-9]*\) .*/\1/p'; }

"$sirvdb" compress "$ref" "$dir/h.sirz" --res 128 --quiet || { echo "FAIL: compress"; exit 1; }
"$sirvdb" decompress "$dir/h.sirz" "$dir/h.vdb" --half-width 3 --grid-name density --quiet &&
  "$sirvdb" decompress "$dir/h.sirz" "$dir/h.ply" --quiet &&
  "$sirvdb" decompress "$dir/h.sirz" "$dir/s.vdb" --quiet || { echo "FAIL: decompress"; exit 1; }
ours=$("$sirvdb" info "$dir/h.ply" | awk '$1 == "vertices" {print $2}')
n=$(verts "$dir/h.vdb" density)
if grep -q "^GRIDS density$" "$dir/bl.txt"; then ok "Blender sees the grid 'density'"; else bad "grids: $(grep GRIDS "$dir/bl.txt")"; fi
if [ -n "$n" ] && [ -n "$ours" ] && awk -v a="$n" -v b="$ours" 'BEGIN{d = a - b; if (d < 0) d = -d; exit !(a > 0 && d <= 0.03 * b)}'; then
  ok "Volume to Mesh: $n vertices, ours $ours"
else
  bad "Volume to Mesh: '$n' vertices, ours '$ours': $(grep -i error "$dir/bl.txt" | head -2)"
fi
if command -v vdb_tool >/dev/null; then
  vdb_tool -quiet -read "$dir/h.vdb" -ls2mesh -write "$dir/vt.obj"
  vt=$(grep -c '^v ' "$dir/vt.obj")
  if [ "$vt" = "$n" ]; then ok "vdb_tool -ls2mesh: $vt vertices, as Blender"; else bad "vdb_tool -ls2mesh $vt vertices, Blender '$n'"; fi
fi
n2=$(verts "$dir/s.vdb" surface)
if [ -n "$n2" ] && [ "$n2" -gt 0 ]; then ok "the default grid 'surface', passed by name: $n2 vertices"; else bad "grid 'surface': '$n2'"; fi
n3=$(verts "$dir/s.vdb" density)
if [ "${n3:-0}" = 0 ]; then ok "a grid name the file lacks gives no mesh"; else bad "grid 'density' of a file without it: $n3 vertices"; fi
echo "blender_interop: $fails failed"
[ "$fails" = 0 ]
