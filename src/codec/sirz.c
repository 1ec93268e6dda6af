/* The .sirz container (src/codec/FORMAT_sirz.md). The parser treats every byte as hostile:
 * each field is range-checked before anything depends on it, and the size must match
 * the header exactly before the CRC is even computed. */
#include "sirz.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "error.h"
#include "sir.h"

#define FIXED_LEN_V1 108u /* header bytes besides the per-stage counts, version 1 */
#define FIXED_LEN 112u    /* versions 2, 3: + the rate position */
#define MAX_BAND 16.0
#define MAX_STREAM 0xFFFFFFFFu

void sv_sirz_put_grid(uint8_t *p, int res, double band, const double center[3], double scale)
{
    sv_put_u32(p, (uint32_t)res);
    sv_put_f64(p + 4, band);
    for (int d = 0; d < 3; d++) sv_put_f64(p + 12 + 8 * d, center[d]);
    sv_put_f64(p + 36, scale);
}

/* The grid fields' ranges, whichever layout held them: K, then band, center, scale. */
static int check_grid(const char *what, uint64_t k, double band, const double g[4], int *res, double *band_out,
                      double center[3], double *scale)
{
    if (k < SV_RES_MIN || k > SV_RES_MAX) return sv_fail("%s: resolution %llu out of range", what, (unsigned long long)k);
    if (!(band > 0.0 && band <= MAX_BAND)) return sv_fail("%s: band %g out of range", what, band);
    for (int d = 0; d < 3; d++)
        if (!(fabs(g[d]) < 1e30)) return sv_fail("%s: center not finite", what);
    if (!(g[3] > 0.0 && g[3] < 1e30)) return sv_fail("%s: scale %g out of range", what, g[3]);
    *res = (int)k, *band_out = band, *scale = g[3];
    memcpy(center, g, 3 * sizeof *center);
    return 0;
}

int sv_sirz_get_grid(const uint8_t *p, const char *what, int *res, double *band, double center[3], double *scale)
{
    double g[4];
    for (int d = 0; d < 3; d++) g[d] = sv_get_f64(p + 12 + 8 * d);
    g[3] = sv_get_f64(p + 36);
    return check_grid(what, sv_get_u32(p), sv_get_f64(p + 4), g, res, band, center, scale);
}

int64_t sv_sirz_latent_side(const sv_sirz *h)
{
    int64_t s = (int64_t)1 << h->stages;
    return ((int64_t)h->res + s - 1) / s;
}

/* Version 4's fields after the grid: S (u8), then varints N, count[0..S-1], the rate
 * position and Lc. The feature stream's length is what the file leaves. */
#define V4_ID_LEN 8u /* the model id's first bytes: enough to tell models apart */
#define V4_GRID_AT (8u + V4_ID_LEN)
#define V4_VARINTS_AT (V4_GRID_AT + SV_SIRZ_GRID_LEN + 1u)
/* Version 7's layout byte: bits 0-1 S - 1, bit 2 the normalisation in binary32, bit 3 a
 * band other than 1 follows it, bits 4-6 the tile shift - 5 (0: one pass), bit 7 zero. */
#define V7_GRID_F32 0x04u
#define V7_BAND 0x08u
#define V7_TILE_AT 4
#define V7_TILE_BASE 5
#define V7_LAYOUT_KNOWN 0x7Fu

static size_t pack_fixed(const sv_sirz *h, uint8_t *b)
{
    size_t hl = FIXED_LEN + 8u * (size_t)h->stages;
    sv_put_u32(b + 8, (uint32_t)hl);
    memcpy(b + 12, h->model_id, 32);
    sv_sirz_put_grid(b + 44, h->res, h->band, h->center, h->scale);
    sv_put_u32(b + 88, (uint32_t)h->stages);
    sv_put_u64(b + 92, h->nlatent);
    for (int s = 0; s < h->stages; s++) sv_put_u64(b + 100 + 8 * s, h->counts[s]);
    uint8_t *p = b + 100 + 8 * h->stages;
    sv_put_u32(p, (uint32_t)h->coords_len);
    sv_put_u32(p + 4, (uint32_t)h->feats_len);
    sv_put_u32(p + 8, h->rate);
    return hl;
}

/* The header's varints from version 4 on: N, the level counts, the rate position, Lc and,
 * when tiled, Lt; written at b + k, returns the header's length. */
static size_t put_varints(const sv_sirz *h, uint8_t *b, size_t k)
{
    k += sv_put_varint(b + k, h->nlatent);
    for (int s = 0; s < h->stages; s++) k += sv_put_varint(b + k, h->counts[s]);
    k += sv_put_varint(b + k, h->rate);
    k += sv_put_varint(b + k, h->coords_len);
    if (h->tile_shift) k += sv_put_varint(b + k, h->tiles_len);
    return k;
}

/* Versions 4 to 6 (5: a decoder flags byte after S; 6: and the tile shift, and when tiled
 * the tile stream's length after Lc). */
static size_t pack_v4(const sv_sirz *h, uint32_t version, uint8_t *b)
{
    memcpy(b + 8, h->model_id, V4_ID_LEN);
    sv_sirz_put_grid(b + V4_GRID_AT, h->res, h->band, h->center, h->scale);
    b[V4_VARINTS_AT - 1] = (uint8_t)h->stages;
    size_t k = V4_VARINTS_AT;
    if (version >= 5) b[k++] = h->flags;
    if (version >= 6) b[k++] = h->tile_shift;
    if (h->tile_shift) b[k++] = h->tile_halo;
    return put_varints(h, b, k);
}

/* Whether x survives a round trip through binary32 (version 7 then stores it in 4 bytes). */
static int is_f32(double x) { return (double)(float)x == x; }

static int grid_is_f32(const sv_sirz *h)
{
    return is_f32(h->center[0]) && is_f32(h->center[1]) && is_f32(h->center[2]) && is_f32(h->scale);
}

/* h's center and scale at b, in binary32 or f64: the bytes written. */
static size_t put_norm(const sv_sirz *h, int f32, uint8_t *b)
{
    double g[4] = {h->center[0], h->center[1], h->center[2], h->scale};
    for (int i = 0; i < 4; i++) {
        if (f32) {
            float f = (float)g[i];
            uint32_t u;
            memcpy(&u, &f, sizeof u);
            sv_put_u32(b + 4 * i, u);
        } else {
            sv_put_f64(b + 8 * i, g[i]);
        }
    }
    return f32 ? 16 : 32;
}

/* The center and scale put_norm wrote at b. */
static void get_norm(const uint8_t *b, int f32, double g[4])
{
    for (int i = 0; i < 4; i++) {
        if (f32) {
            uint32_t u = sv_get_u32(b + 4 * i);
            float f;
            memcpy(&f, &u, sizeof f);
            g[i] = f;
        } else {
            g[i] = sv_get_f64(b + 8 * i);
        }
    }
}

/* Version 7: K as a varint, the layout byte, the decoder flags, the normalisation in
 * binary32 when every value is one (sv_norm_compact makes them so) and the band only when
 * it is not 1. */
static size_t pack_v7(const sv_sirz *h, uint8_t *b)
{
    memcpy(b + 8, h->model_id, V4_ID_LEN);
    size_t k = 8 + V4_ID_LEN;
    k += sv_put_varint(b + k, (uint64_t)h->res);
    int f32 = grid_is_f32(h), band = h->band != 1.0;
    b[k++] = (uint8_t)((h->stages - 1) | (f32 ? V7_GRID_F32 : 0) | (band ? V7_BAND : 0) |
                       (h->tile_shift ? (h->tile_shift - V7_TILE_BASE) << V7_TILE_AT : 0));
    b[k++] = h->flags;
    k += put_norm(h, f32, b + k);
    if (band) sv_put_f64(b + k, h->band), k += 8;
    if (h->tile_shift) b[k++] = h->tile_halo;
    return put_varints(h, b, k);
}

int sv_sirz_pack(const sv_sirz *h, uint8_t **out, size_t *n)
{
    *out = NULL, *n = 0;
    if (h->stages < 1 || h->stages > SV_SIRZ_MAX_STAGES) return sv_fail("sirz: %d stages", h->stages);
    if (h->coords_len > MAX_STREAM || h->feats_len > MAX_STREAM || h->tiles_len > MAX_STREAM)
        return sv_fail("sirz: stream over 4 GiB");
    uint32_t version = h->version ? h->version : SV_SIRZ_VERSION;
    if (version < 2 || version > SV_SIRZ_VERSION) return sv_fail("sirz: cannot write version %u", version);
    if (h->flags & ~SV_SIRZ_FLAGS_KNOWN) return sv_fail("sirz: unknown decoder flags 0x%02x", h->flags);
    if (h->flags && version < 5) return sv_fail("sirz: decoder flags need version 5, not %u", version);
    if (h->tile_shift && (version < 6 || h->tile_shift < SV_SIRZ_MIN_TILE_SHIFT || h->tile_shift > SV_SIRZ_MAX_TILE_SHIFT))
        return sv_fail("sirz: decoder tile shift %u (version %u)", h->tile_shift, version);
    if (!h->tile_shift && h->tiles_len) return sv_fail("sirz: a tile stream in an untiled file");
    if ((h->flags & SV_SIRZ_ISLANDS) && (version < 7 || h->tile_shift))
        return sv_fail("sirz: the island flip is for version 7 files in one pass");
    /* room for any layout: the varints take at most 10 bytes each */
    size_t hmax = version >= 4 ? V4_VARINTS_AT + 3u + 8u + 10u * (5 + (size_t)h->stages) : FIXED_LEN + 8u * (size_t)h->stages;
    size_t cap = hmax + h->coords_len + h->tiles_len + h->feats_len + 4;
    uint8_t *b = malloc(cap);
    if (!b) return sv_fail("out of memory (%zu bytes)", cap);
    memcpy(b, "SIRZ", 4);
    sv_put_u32(b + 4, version);
    size_t hl = version >= 7 ? pack_v7(h, b) : version >= 4 ? pack_v4(h, version, b) : pack_fixed(h, b);
    size_t total = hl + h->coords_len + h->tiles_len + h->feats_len + 4;
    if (h->coords_len) memcpy(b + hl, h->coords, h->coords_len);
    if (h->tiles_len) memcpy(b + hl + h->coords_len, h->tiles, h->tiles_len);
    if (h->feats_len) memcpy(b + hl + h->coords_len + h->tiles_len, h->feats, h->feats_len);
    sv_put_u32(b + total - 4, sv_crc32(b, total - 4));
    *out = b, *n = total;
    return 0;
}

/* The level counts from the latent count down: each level keeps at most the 8 children of
 * every voxel kept one level coarser. */
static int check_counts(const sv_sirz *h, const char *what)
{
    int64_t side = sv_sirz_latent_side(h);
    if (h->nlatent < 1 || h->nlatent > (uint64_t)(side * side * side))
        return sv_fail("%s: %llu latents for a %lld^3 latent grid (corrupt header)", what,
                       (unsigned long long)h->nlatent, (long long)side);
    uint64_t above = h->nlatent;
    for (int s = h->stages - 1; s >= 0; s--) {
        if (h->counts[s] < 1 || h->counts[s] > 8 * above)
            return sv_fail("%s: level %d keeps %llu voxels of at most %llu (corrupt header)", what, s,
                           (unsigned long long)h->counts[s], (unsigned long long)(8 * above));
        above = h->counts[s];
    }
    return 0;
}

/* Versions 1-3: every field at a fixed offset, both stream lengths stored. */
static int parse_fixed(const uint8_t *buf, size_t n, const char *what, sv_sirz *h)
{
    if (n < 92) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    uint32_t stages = sv_get_u32(buf + 88);
    if (stages < 1 || stages > SV_SIRZ_MAX_STAGES) return sv_fail("%s: %u stages (corrupt header)", what, stages);
    h->stages = (int)stages;
    size_t hl = (h->version == 1 ? FIXED_LEN_V1 : FIXED_LEN) + 8u * (size_t)h->stages;
    if (sv_get_u32(buf + 8) != hl) return sv_fail("%s: header length %u, expected %zu", what, sv_get_u32(buf + 8), hl);
    if (n < hl + 4) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    memcpy(h->model_id, buf + 12, 32);
    h->id_len = 32;
    if (sv_sirz_get_grid(buf + 44, what, &h->res, &h->band, h->center, &h->scale)) return -1;
    h->nlatent = sv_get_u64(buf + 92);
    for (int s = 0; s < h->stages; s++) h->counts[s] = sv_get_u64(buf + 100 + 8 * s);
    if (check_counts(h, what)) return -1;
    const uint8_t *p = buf + 100 + 8 * h->stages;
    h->coords_len = sv_get_u32(p);
    h->feats_len = sv_get_u32(p + 4);
    h->rate = h->version == 1 ? 0 : sv_get_u32(p + 8); /* checked against the model by the codec */
    h->header_len = hl;
    return 0;
}

/* The header's varints from version 4 on (put_varints), at buf + k; then the streams'
 * lengths against what the file has. */
static int parse_varints(const uint8_t *buf, size_t n, size_t k, const char *what, sv_sirz *h)
{
    uint64_t v[4 + SV_SIRZ_MAX_STAGES] = {0};
    int nv = 3 + h->stages + (h->tile_shift ? 1 : 0);
    for (int i = 0; i < nv; i++) {
        size_t got = sv_get_varint(buf + k, n - k, &v[i]);
        if (!got) return sv_fail("%s: truncated or corrupt header (%zu bytes)", what, n);
        k += got;
    }
    h->nlatent = v[0];
    for (int s = 0; s < h->stages; s++) h->counts[s] = v[1 + s];
    if (check_counts(h, what)) return -1;
    uint64_t rate = v[1 + h->stages], lc = v[2 + h->stages];
    if (rate > UINT32_MAX) return sv_fail("%s: rate position %llu (corrupt header)", what, (unsigned long long)rate);
    h->rate = (uint32_t)rate; /* checked against the model by the codec */
    uint64_t lt = h->tile_shift ? v[3 + h->stages] : 0;
    if (n < k + 4 || lc > n - k - 4 || lt > n - k - 4 - lc)
        return sv_fail("%s: truncated (%zu bytes, the header needs %llu)", what, n, (unsigned long long)(k + 4 + lc + lt));
    h->coords_len = (size_t)lc;
    h->tiles_len = (size_t)lt;
    h->feats_len = n - k - 4 - h->coords_len - h->tiles_len;
    h->header_len = k;
    return 0;
}

/* Versions 4 to 6: the fixed part, (5:) the decoder flags, (6:) the tile shift, then
 * varints; the feature stream takes what is left. */
static int parse_v4(const uint8_t *buf, size_t n, const char *what, sv_sirz *h)
{
    if (n < V4_VARINTS_AT) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    memcpy(h->model_id, buf + 8, V4_ID_LEN);
    h->id_len = V4_ID_LEN;
    if (sv_sirz_get_grid(buf + V4_GRID_AT, what, &h->res, &h->band, h->center, &h->scale)) return -1;
    uint8_t stages = buf[V4_VARINTS_AT - 1];
    if (stages < 1 || stages > SV_SIRZ_MAX_STAGES) return sv_fail("%s: %u stages (corrupt header)", what, stages);
    h->stages = stages;
    size_t k = V4_VARINTS_AT;
    if (h->version >= 5) {
        if (n < k + 1) return sv_fail("%s: truncated header (%zu bytes)", what, n);
        h->flags = buf[k++];
        if (h->flags & ~SV_SIRZ_FLAGS_KNOWN)
            return sv_fail("%s: unknown decoder flags 0x%02x (corrupt file, or made by a newer sirvdb)", what, h->flags);
    }
    if (h->version >= 6) {
        if (n < k + 1) return sv_fail("%s: truncated header (%zu bytes)", what, n);
        h->tile_shift = buf[k++];
        if (h->tile_shift && (h->tile_shift < SV_SIRZ_MIN_TILE_SHIFT || h->tile_shift > SV_SIRZ_MAX_TILE_SHIFT))
            return sv_fail("%s: decoder tile shift %u outside %d..%d (corrupt header)", what, h->tile_shift,
                           SV_SIRZ_MIN_TILE_SHIFT, SV_SIRZ_MAX_TILE_SHIFT);
        if (h->tile_shift) {
            if (n < k + 1) return sv_fail("%s: truncated header (%zu bytes)", what, n);
            h->tile_halo = buf[k++]; /* any value: at most 255 latent cells */
        }
    }
    return parse_varints(buf, n, k, what, h);
}

/* Version 7 (pack_v7). */
static int parse_v7(const uint8_t *buf, size_t n, const char *what, sv_sirz *h)
{
    size_t k = 8 + V4_ID_LEN;
    uint64_t res;
    size_t got = n > k ? sv_get_varint(buf + k, n - k, &res) : 0;
    if (!got || n < k + got + 2) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    memcpy(h->model_id, buf + 8, V4_ID_LEN);
    h->id_len = V4_ID_LEN;
    k += got;
    uint8_t layout = buf[k++];
    h->flags = buf[k++];
    if (layout & ~V7_LAYOUT_KNOWN) return sv_fail("%s: layout byte 0x%02x (corrupt header)", what, layout);
    if (h->flags & ~SV_SIRZ_FLAGS_KNOWN)
        return sv_fail("%s: unknown decoder flags 0x%02x (corrupt file, or made by a newer sirvdb)", what, h->flags);
    h->stages = (layout & 3) + 1;
    int f32 = !!(layout & V7_GRID_F32), band = !!(layout & V7_BAND), tile = (layout >> V7_TILE_AT) & 7;
    if (tile) {
        h->tile_shift = (uint8_t)(tile + V7_TILE_BASE);
        if (h->tile_shift > SV_SIRZ_MAX_TILE_SHIFT)
            return sv_fail("%s: decoder tile shift %u outside %d..%d (corrupt header)", what, h->tile_shift,
                           SV_SIRZ_MIN_TILE_SHIFT, SV_SIRZ_MAX_TILE_SHIFT);
    }
    size_t need = 4u * (f32 ? 4u : 8u) + (band ? 8u : 0u) + (tile ? 1u : 0u);
    if (n < k + need) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    double g[4];
    get_norm(buf + k, f32, g);
    double b = band ? sv_get_f64(buf + k + 4u * (f32 ? 4u : 8u)) : 1.0;
    if (check_grid(what, res, b, g, &h->res, &h->band, h->center, &h->scale)) return -1;
    k += need;
    if (tile) h->tile_halo = buf[k - 1]; /* any value: at most 255 latent cells */
    return parse_varints(buf, n, k, what, h);
}

int sv_sirz_parse(const uint8_t *buf, size_t n, const char *what, sv_sirz *h)
{
    memset(h, 0, sizeof *h);
    if (n < 12 || memcmp(buf, "SIRZ", 4) != 0) return sv_fail("%s: not a sirvdb compressed file (bad magic)", what);
    uint32_t version = sv_get_u32(buf + 4);
    if (version < 1 || version > SV_SIRZ_VERSION)
        return sv_fail("%s: format version %u, this sirvdb reads versions 1 to %d", what, version, SV_SIRZ_VERSION);
    h->version = version;
    if (version >= 7 ? parse_v7(buf, n, what, h) : version >= 4 ? parse_v4(buf, n, what, h) : parse_fixed(buf, n, what, h))
        return -1;
    if ((h->flags & SV_SIRZ_ISLANDS) && (version < 7 || h->tile_shift)) /* sirvdb 0.12 writes it in one pass only */
        return sv_fail("%s: the island flip in a %s file (corrupt header)", what, h->tile_shift ? "tiled" : "version 5 or 6");
    uint64_t want = (uint64_t)h->header_len + h->coords_len + h->tiles_len + h->feats_len + 4;
    if (want != n)
        return sv_fail("%s: %s (%zu bytes, the header says %llu)", what, n < want ? "truncated" : "trailing bytes",
                       n, (unsigned long long)want);
    if (sv_crc32(buf, n - 4) != sv_get_u32(buf + n - 4)) return sv_fail("%s: CRC mismatch (corrupt file)", what);
    h->coords = buf + h->header_len;
    h->tiles = h->tiles_len ? buf + h->header_len + h->coords_len : NULL;
    h->feats = buf + h->header_len + h->coords_len + h->tiles_len;
    return 0;
}

/* What a container holds for every frame is the image's magic, version, model id and K
 * (bytes 0 to the layout byte) and the normalisation and band after the flags byte. */
int sv_sirz_strip(const uint8_t *img, size_t n, uint8_t **out, size_t *on)
{
    *out = NULL, *on = 0;
    uint64_t res;
    size_t k = 8 + V4_ID_LEN, got = n > k ? sv_get_varint(img + k, n - k, &res) : 0;
    if (n < 12 || memcmp(img, "SIRZ", 4) || sv_get_u32(img + 4) != 7 || !got || n < k + got + 2)
        return sv_fail("sirz: only a version 7 image can be stripped");
    k += got;
    uint8_t layout = img[k];
    size_t grid = 4u * ((layout & V7_GRID_F32) ? 4u : 8u) + ((layout & V7_BAND) ? 8u : 0u);
    if (n < k + 2 + grid + 4) return sv_fail("sirz: a truncated image");
    *on = n - grid - k;
    if (!(*out = malloc(*on))) return sv_fail("out of memory (%zu bytes)", *on);
    memcpy(*out, img + k, 2);
    memcpy(*out + 2, img + k + 2 + grid, n - k - 2 - grid);
    return 0;
}

int sv_sirz_unstrip(const uint8_t *b, size_t bn, const uint8_t id[8], int res, double band, const double center[3],
                    double scale, const char *what, uint8_t **img, size_t *n)
{
    *img = NULL, *n = 0;
    if (bn < 2) return sv_fail("%s: %zu bytes, too short for a frame", what, bn);
    uint8_t layout = b[0];
    int f32 = !!(layout & V7_GRID_F32), has_band = !!(layout & V7_BAND);
    sv_sirz g = {.res = res, .band = band, .scale = scale};
    memcpy(g.center, center, sizeof g.center);
    if (f32 && !grid_is_f32(&g)) return sv_fail("%s: a binary32 normalisation in a sequence of f64 ones (corrupt file)", what);
    size_t grid = 4u * (f32 ? 4u : 8u) + (has_band ? 8u : 0u), cap = bn + 8 + V4_ID_LEN + 10 + grid;
    uint8_t *o = malloc(cap);
    if (!o) return sv_fail("out of memory (%zu bytes)", cap);
    memcpy(o, "SIRZ", 4);
    sv_put_u32(o + 4, 7);
    memcpy(o + 8, id, V4_ID_LEN);
    size_t k = 8 + V4_ID_LEN;
    k += sv_put_varint(o + k, (uint64_t)(res > 0 ? res : 0));
    memcpy(o + k, b, 2), k += 2;
    k += put_norm(&g, f32, o + k);
    if (has_band) sv_put_f64(o + k, band), k += 8;
    memcpy(o + k, b + 2, bn - 2), k += bn - 2;
    *img = o, *n = k;
    return 0;
}
