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
python3 - "$t" "$row" "$out" <<'PY'
import struct, sys, zlib
def read(fn):
    d = open(fn, 'rb').read(); i = 8; idat = b''
    while i < len(d):
        l = struct.unpack('>I', d[i:i+4])[0]; typ = d[i+4:i+8]; c = d[i+8:i+8+l]; i += 12 + l
        if typ == b'IHDR': w, h, bd, ct = struct.unpack('>IIBB', c[:10])
        elif typ == b'IDAT': idat += c
    bpp = 3 if ct == 2 else 4
    raw = zlib.decompress(idat); stride = w * bpp; rows = []; prev = bytearray(stride); p = 0
    for y in range(h):
        f = raw[p]; line = bytearray(raw[p+1:p+1+stride]); p += 1 + stride
        for x in range(stride):
            a = line[x-bpp] if x >= bpp else 0; b = prev[x]; cc = prev[x-bpp] if x >= bpp else 0
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + ((a + b) >> 1)) & 255
            elif f == 4:
                pa, pb, pc = abs(b - cc), abs(a - cc), abs(a + b - 2 * cc)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else cc)) & 255
        rows.append(bytes(line[i] for i in range(stride) if bpp == 3 or i % 4 != 3)); prev = line
    return w, h, rows
t, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
grid = [[read(f"{t}/{r}-{k}.png") for k in ("in", "old", "new")] for r in range(n)]
w, h = grid[0][0][0], grid[0][0][1]; gap = 6
W = 3 * w + 2 * gap; H = n * h + (n - 1) * gap
img = []
for r in range(n):
    for y in range(h):
        line = b''.join(grid[r][k][2][y] + (b'\x40' * 3 * gap if k < 2 else b'') for k in range(3))
        img.append(line)
    if r < n - 1: img += [b'\x40' * 3 * W] * gap
def chunk(tag, data): return struct.pack('>I', len(data)) + tag + data + struct.pack('>I', zlib.crc32(tag + data) & 0xffffffff)
png = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', W, H, 8, 2, 0, 0, 0))
png += chunk(b'IDAT', zlib.compress(b''.join(b'\x00' + l for l in img), 9)) + chunk(b'IEND', b'')
open(out, 'wb').write(png)
PY
echo "pits_strip.sh: $out: $row rows (input | decoded before | decoded now)"
