#!/usr/bin/env bash
# The tiled decoder against one pass on the same latents (benchmarks/SCALE.md): compresses
# MESH at K twice, once with a --max-memory that lets the file decode in one pass and once
# with MAXMEM (a tiled file), decodes both and prints per file: bytes, whole-command seconds
# and peak RSS of compress and decompress (/usr/bin/time), the decoder's tiles, surface
# Chamfer-L1 against MESH (`sirvdb eval`) and boundary edges (`sirvdb info`).
# usage: benchmarks/tiles.sh MESH K MAXMEM [--sirvdb PATH]   e.g. helical_gear.ply 1024 2G
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 3 ] || { sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 2; }
mesh=$1 res=$2 maxmem=$3; shift 3
sirvdb="$root/build/sirvdb"
[ "${1:-}" = --sirvdb ] && sirvdb=$2
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
printf 'decoder\tbytes\tcompress_s\tcompress_rss_kb\tdecompress_s\tdecompress_rss_kb\tsurface_chamfer_l1\tboundary_edges\n'
for mode in one tiled; do
  mm=64G; [ $mode = tiled ] && mm=$maxmem
  # one pass: --decode-memory beyond the band's one-pass decode; tiled: MAXMEM for both
  /usr/bin/time -f "%e %M" -o "$work/ct" "$sirvdb" compress "$mesh" "$work/f.sirz" --res "$res" --max-memory "$mm" \
    $([ $mode = one ] && echo --decode-memory 64G) >"$work/c.txt" 2>&1
  /usr/bin/time -f "%e %M" -o "$work/dt" "$sirvdb" decompress "$work/f.sirz" "$work/f.ply" --max-memory 64G >"$work/d.txt" 2>&1
  tiles=$(sed -n 's/.*(decoded in \([0-9]* tiles of [0-9]*\)).*/\1/p' "$work/d.txt"); tiles=${tiles:-one pass}
  e=$("$sirvdb" eval "$mesh" "$work/f.ply" --json | sed -n 's/.*"surface_chamfer_l1": \([0-9.e+-]*\).*/\1/p')
  be=$("$sirvdb" info "$work/f.ply" | sed -n 's/^ *boundary edges *\([0-9]*\).*/\1/p')
  read -r cs cr <"$work/ct"; read -r ds dr <"$work/dt"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$tiles" "$(stat -c %s "$work/f.sirz")" "$cs" "$cr" "$ds" "$dr" "$e" "$be"
done
