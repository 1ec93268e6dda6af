/* The .sirz compressed file (format: src/codec/FORMAT_sirz.md): a header naming the model and
 * the grid, the latent coordinate stream (octree_coder.h) and the latent feature stream
 * (latent_coder.h), and a CRC-32 of everything before it. This layer only packs and
 * validates bytes; codec.h runs the network. */
#ifndef SIRVDB_SIRZ_H
#define SIRVDB_SIRZ_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "latent_coder.h"
#include "snc_model.h"

#define SV_SIRZ_VERSION 7 /* 6: a header of fixed-width grid fields; 5: untiled; 4: no decoder flags; 3: fixed-width header; 2: also static feature tables; 1: also no rate field */
#define SV_SIRZ_FACE_RULE 1u /* decoder flag: the completion's face rule (snc_net.h SV_SNC_FACE_RULE) */
#define SV_SIRZ_CLOSE 2u /* decoder flag: the closing of cubes that lack one corner (snc_net.h SV_SNC_CLOSE) */
#define SV_SIRZ_SIX 4u /* decoder flag: the completion takes cubes with 6 of 8 corners kept (snc_net.h SV_SNC_SIX) */
#define SV_SIRZ_ISLANDS 8u /* decoder flag: the island flip (snc_net.h SV_SNC_ISLANDS); version 7, one-pass files only */
#define SV_SIRZ_FLAGS_KNOWN (SV_SIRZ_FACE_RULE | SV_SIRZ_CLOSE | SV_SIRZ_SIX | SV_SIRZ_ISLANDS)
#define SV_SIRZ_MIN_LEN 43u /* the shortest file any version can be (version 7, one stage, K < 128, binary32 grid, empty streams) */
#define SV_SIRZ_RATE_ONE 1024u /* rate positions are stored in 1/1024 steps */
#define SV_SIRZ_MAX_STAGES SV_SNC_MAX_STAGES
#define SV_SIRZ_MIN_TILE_SHIFT 6  /* decoder tiles of 64 finest voxels (snc_net.h SV_SNC_MIN_TILE) */
#define SV_SIRZ_MAX_TILE_SHIFT 11 /* to 2048, the largest K */

typedef struct sv_sirz {
    uint32_t version;     /* as parsed (1..SV_SIRZ_VERSION); to pack: 0 for SV_SIRZ_VERSION */
    uint8_t model_id[32]; /* SHA-256 of the model file the decoder must use */
    int id_len;           /* as parsed: the bytes of model_id the file holds (32; 8 from version 4) */
    size_t header_len;    /* as parsed: the offset of the coordinate stream */
    int res;              /* K */
    double band;          /* B */
    double center[3], scale; /* the normalisation (DESIGN.md) */
    int stages;           /* the model's Down steps */
    uint64_t nlatent;     /* latent voxels (stride 2^stages) */
    uint64_t counts[SV_SIRZ_MAX_STAGES]; /* voxels to keep per decoder level, finest first */
    uint32_t rate;        /* the model's rate position times SV_SIRZ_RATE_ONE (0 in version 1) */
    uint8_t flags;        /* decoder flags (SV_SIRZ_FACE_RULE, SV_SIRZ_CLOSE, SV_SIRZ_SIX; version 5, 0 before) */
    uint8_t tile_shift;   /* version 6 and up: the decoder runs in tiles of 2^tile_shift finest voxels; 0: one pass.
                             counts[] then hold the largest of any tile's counts */
    uint8_t tile_halo;    /* tiled: each tile decodes from the latents within tile_halo latent cells of it */
    const uint8_t *coords; /* the coordinate stream (points into the parsed buffer) */
    size_t coords_len;
    const uint8_t *tiles;  /* tiled (version 6 and up): the tile stream (every tile's level counts, FORMAT_sirz.md) */
    size_t tiles_len;
    const uint8_t *feats;  /* the feature stream (coded as sv_sirz_feature_coding says) */
    size_t feats_len;
} sv_sirz;

/* The grid fields both containers store (.sirz at 44, .sirs at 40): K (u32), band (f64),
 * center (3 x f64), scale (f64), 44 bytes. get checks each field's range (errors name
 * what). */
#define SV_SIRZ_GRID_LEN 44
void sv_sirz_put_grid(uint8_t *p, int res, double band, const double center[3], double scale);
int sv_sirz_get_grid(const uint8_t *p, const char *what, int *res, double *band, double center[3], double *scale);

/* Writes h and its streams as one file image (malloc'd, *out; the caller frees it) as
 * version h->version (2..7; 0: 7, which stores the normalisation in binary32 when all of
 * it is exactly binary32). Returns 0 or -1. */
int sv_sirz_pack(const sv_sirz *h, uint8_t **out, size_t *n);

/* Parses and validates an image: magic, version, every field's range, the counts'
 * consistency, the exact size and the CRC. The streams point into buf. Errors name
 * `what`. Returns 0 or -1. */
int sv_sirz_parse(const uint8_t *buf, size_t n, const char *what, sv_sirz *h);

/* A version 7 image without what a sequence's container holds for every frame (magic,
 * version, model id, K, the normalisation and band): malloc'd *out, *on bytes. 0 or -1. */
int sv_sirz_strip(const uint8_t *img, size_t n, uint8_t **out, size_t *on);

/* The version 7 image of stripped bytes b with those fields put back (the image's CRC then
 * checks them too; sv_sirz_parse it). Errors name what. 0 or -1. */
int sv_sirz_unstrip(const uint8_t *b, size_t bn, const uint8_t id[8], int res, double band, const double center[3],
                    double scale, const char *what, uint8_t **img, size_t *n);

/* Whether a parsed file names the model with this id (the first h->id_len bytes match). */
static inline int sv_sirz_names_model(const sv_sirz *h, const uint8_t id[32])
{
    return !memcmp(h->model_id, id, (size_t)h->id_len);
}

/* How the feature stream of a parsed file is coded: static tables up to version 2,
 * context-adaptive from version 3 (latent_coder.h). */
static inline sv_latent_coding sv_sirz_feature_coding(const sv_sirz *h)
{
    return h->version >= 3 ? SV_LATENT_CONTEXT : SV_LATENT_STATIC;
}

/* The latent grid's side: ceil(K / 2^stages); latent coordinates lie in [0, side). */
int64_t sv_sirz_latent_side(const sv_sirz *h);

#endif
