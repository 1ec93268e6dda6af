#!/usr/bin/env bash
# Pictures of decoded surfaces next to the input, to look for pits: every mesh given is
# compressed once (K = 256, the default model, named by MODEL for the old build's
# --model; default medium) and its file decoded by the decoder of
# OLD_SIRVDB (a build before the surface completion) and of this build; vdb_render draws
# the input's band, both decodes (our band, so a dropped voxel shows), close up.
#   benchmarks/pits_strip.sh OLD_SIRVDB OUT.png MESH...
set -euo pipefail
old=$1 out=$2; shift 2
root=$(cd "$(dirname "$0")/.." && pwd)
new=$root/build/sirvdb
t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
row=0
for m in "$@"; do
  "$new" mesh2vdb "$m" "$t/in.vdb" --quiet
  "$new" compress "$m" "$t/c.sirz" --quiet
  "$old" decompress "$t/c.sirz" "$t/old.vdb" --model "${MODEL:-medium}" >/dev/null
  "$new" decompress "$t/c.sirz" "$t/new.vdb" --half-width 0 --quiet
  # the camera in front of the mesh's bounding box (+z), close enough to see a voxel
  read -r cx cy cz d < <("$new" info "$m" | awk '/bbox min/ {for (i = 0; i < 3; i++) lo[i] = $(3 + i)}
    /bbox max/ {for (i = 0; i < 3; i++) hi[i] = $(3 + i)}
    END {e = 0; for (i = 0; i < 3; i++) if (hi[i] - lo[i] > e) e = hi[i] - lo[i];
         printf "%g %g %g %g\n", (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2, 1.05 * e}')
  for f in in old new; do
    vdb_render "$t/$f.vdb" "$t/$row-$f.png" -res 360x480 -translate "$cx,$cy,$(awk -v z="$cz" -v d="$d" 'BEGIN {print z + d}')" \
      -lookat "$cx,$cy,$cz" -samples 2 >/dev/null
  done
  row=$((row + 1))
done
files=()
for ((r = 0; r < row; r++)); do files+=("$t/$r-in.png" "$t/$r-old.png" "$t/$r-new.png"); done
python3 "$root/benchmarks/png_grid.py" "$out" 3 "${files[@]}"
echo "pits_strip.sh: $out: $row rows (input | decoded before | decoded now)"
