# Pictures side by side: python3 png_grid.py OUT.png COLS IN.png... (row-major, all the
# same size, 8-bit RGB or RGBA PNGs as vdb_render writes them), with grey gaps. Plain
# Python (zlib, struct): no imaging library on these machines.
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
out, cols, files = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
n = len(files) // cols
grid = [[read(files[r * cols + k]) for k in range(cols)] for r in range(n)]
w, h = grid[0][0][0], grid[0][0][1]; gap = 6
W = cols * w + (cols - 1) * gap; H = n * h + (n - 1) * gap
img = []
for r in range(n):
    for y in range(h):
        line = b''.join(grid[r][k][2][y] + (b'\x40' * 3 * gap if k < cols - 1 else b'') for k in range(cols))
        img.append(line)
    if r < n - 1: img += [b'\x40' * 3 * W] * gap
def chunk(tag, data): return struct.pack('>I', len(data)) + tag + data + struct.pack('>I', zlib.crc32(tag + data) & 0xffffffff)
png = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', W, H, 8, 2, 0, 0, 0))
png += chunk(b'IDAT', zlib.compress(b''.join(b'\x00' + l for l in img), 9)) + chunk(b'IEND', b'')
open(out, 'wb').write(png)
