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

int sv_sirz_get_grid(const uint8_t *p, const char *what, int *res, double *band, double center[3], double *scale)
{
    uint32_t k = sv_get_u32(p);
    if (k < SV_RES_MIN || k > SV_RES_MAX) return sv_fail("%s: resolution %u out of range", what, k);
    *res = (int)k;
    *band = sv_get_f64(p + 4);
    if (!(*band > 0.0 && *band <= MAX_BAND)) return sv_fail("%s: band %g out of range", what, *band);
    for (int d = 0; d < 3; d++) {
        center[d] = sv_get_f64(p + 12 + 8 * d);
        if (!(fabs(center[d]) < 1e30)) return sv_fail("%s: center not finite", what);
    }
    *scale = sv_get_f64(p + 36);
    if (!(*scale > 0.0 && *scale < 1e30)) return sv_fail("%s: scale %g out of range", what, *scale);
    return 0;
}

size_t sv_sirz_header_len(int stages) { return FIXED_LEN + 8u * (size_t)stages; }

int64_t sv_sirz_latent_side(const sv_sirz *h)
{
    int64_t s = (int64_t)1 << h->stages;
    return ((int64_t)h->res + s - 1) / s;
}

int sv_sirz_pack(const sv_sirz *h, uint8_t **out, size_t *n)
{
    *out = NULL, *n = 0;
    if (h->stages < 1 || h->stages > SV_SIRZ_MAX_STAGES) return sv_fail("sirz: %d stages", h->stages);
    if (h->coords_len > MAX_STREAM || h->feats_len > MAX_STREAM) return sv_fail("sirz: stream over 4 GiB");
    uint32_t version = h->version ? h->version : SV_SIRZ_VERSION;
    if (version < 2 || version > SV_SIRZ_VERSION) return sv_fail("sirz: cannot write version %u", version);
    size_t hl = sv_sirz_header_len(h->stages), total = hl + h->coords_len + h->feats_len + 4;
    uint8_t *b = malloc(total);
    if (!b) return sv_fail("out of memory (%zu bytes)", total);
    memcpy(b, "SIRZ", 4);
    sv_put_u32(b + 4, version);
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
    if (h->coords_len) memcpy(b + hl, h->coords, h->coords_len);
    if (h->feats_len) memcpy(b + hl + h->coords_len, h->feats, h->feats_len);
    sv_put_u32(b + total - 4, sv_crc32(b, total - 4));
    *out = b, *n = total;
    return 0;
}

int sv_sirz_parse(const uint8_t *buf, size_t n, const char *what, sv_sirz *h)
{
    memset(h, 0, sizeof *h);
    if (n < 12 || memcmp(buf, "SIRZ", 4) != 0) return sv_fail("%s: not a sirvdb compressed file (bad magic)", what);
    uint32_t version = sv_get_u32(buf + 4);
    if (version < 1 || version > SV_SIRZ_VERSION)
        return sv_fail("%s: format version %u, this sirvdb reads versions 1 to %d", what, version, SV_SIRZ_VERSION);
    if (n < 92) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    uint32_t stages = sv_get_u32(buf + 88);
    if (stages < 1 || stages > SV_SIRZ_MAX_STAGES) return sv_fail("%s: %u stages (corrupt header)", what, stages);
    h->stages = (int)stages;
    h->version = version;
    size_t hl = (version == 1 ? FIXED_LEN_V1 : FIXED_LEN) + 8u * (size_t)h->stages;
    if (sv_get_u32(buf + 8) != hl) return sv_fail("%s: header length %u, expected %zu", what, sv_get_u32(buf + 8), hl);
    if (n < hl + 4) return sv_fail("%s: truncated header (%zu bytes)", what, n);
    memcpy(h->model_id, buf + 12, 32);
    if (sv_sirz_get_grid(buf + 44, what, &h->res, &h->band, h->center, &h->scale)) return -1;
    h->nlatent = sv_get_u64(buf + 92);
    int64_t side = sv_sirz_latent_side(h);
    if (h->nlatent < 1 || h->nlatent > (uint64_t)(side * side * side))
        return sv_fail("%s: %llu latents for a %lld^3 latent grid (corrupt header)", what,
                       (unsigned long long)h->nlatent, (long long)side);
    /* each level keeps at most the 8 children of every voxel kept one level coarser */
    uint64_t above = h->nlatent;
    for (int s = h->stages - 1; s >= 0; s--) {
        h->counts[s] = sv_get_u64(buf + 100 + 8 * s);
        if (h->counts[s] < 1 || h->counts[s] > 8 * above)
            return sv_fail("%s: level %d keeps %llu voxels of at most %llu (corrupt header)", what, s,
                           (unsigned long long)h->counts[s], (unsigned long long)(8 * above));
        above = h->counts[s];
    }
    const uint8_t *p = buf + 100 + 8 * h->stages;
    h->coords_len = sv_get_u32(p);
    h->feats_len = sv_get_u32(p + 4);
    h->rate = version == 1 ? 0 : sv_get_u32(p + 8); /* checked against the model by the codec */
    uint64_t want = (uint64_t)hl + h->coords_len + h->feats_len + 4;
    if (want != n)
        return sv_fail("%s: %s (%zu bytes, the header says %llu)", what, n < want ? "truncated" : "trailing bytes",
                       n, (unsigned long long)want);
    if (sv_crc32(buf, n - 4) != sv_get_u32(buf + n - 4)) return sv_fail("%s: CRC mismatch (corrupt file)", what);
    h->coords = buf + hl;
    h->feats = buf + hl + h->coords_len;
    return 0;
}
