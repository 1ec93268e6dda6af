#!/usr/bin/env bash
# The README's first command: installs the Debian packages, builds sirvdb, and runs the
# main job on the shipped example: mesh -> compressed file (.sirz) -> decoded mesh, and
# the lossless-SDF round trip mesh -> level set (.vdb) -> mesh, each with file sizes,
# stage times and the error against the input.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" >/dev/null
echo "built build/sirvdb"
mesh=${1:-examples/homer.ply}
out=build/example
mkdir -p "$out"
echo
echo "== sirvdb mesh2vdb $mesh $out/example.vdb"
build/sirvdb mesh2vdb "$mesh" "$out/example.vdb"
echo
echo "== sirvdb vdb2mesh $out/example.vdb $out/example.ply"
build/sirvdb vdb2mesh "$out/example.vdb" "$out/example.ply"
echo
echo "== sirvdb eval $mesh $out/example.ply"
build/sirvdb eval "$mesh" "$out/example.ply"
echo
echo "== sirvdb compress $mesh $out/example.sirz"
build/sirvdb compress "$mesh" "$out/example.sirz"
echo
echo "== sirvdb decompress $out/example.sirz $out/decoded.ply"
build/sirvdb decompress "$out/example.sirz" "$out/decoded.ply"
echo
echo "== sirvdb eval $mesh $out/decoded.ply"
build/sirvdb eval "$mesh" "$out/decoded.ply"
echo
printf 'input %s: %s bytes; level set: %s bytes; its mesh: %s bytes; compressed: %s bytes; decoded mesh: %s bytes\n' \
  "$mesh" "$(stat -c %s "$mesh")" "$(stat -c %s "$out/example.vdb")" "$(stat -c %s "$out/example.ply")" \
  "$(stat -c %s "$out/example.sirz")" "$(stat -c %s "$out/decoded.ply")"
