/* The sirvdb codec: a SIR (sir.h) through the SNC encoder, rounding, and the two
 * lossless coders into a .sirz image, and back through the decoder network. Encoder
 * and decoder may run on different backends or devices: everything that is entropy
 * coded is an integer, so a file decodes to the same latents everywhere. */
#ifndef SIRVDB_CODEC_H
#define SIRVDB_CODEC_H

#include <stddef.h>
#include <stdint.h>

#include "sir.h"
#include "sirz.h"
#include "snc_model.h"
#include "snc_net.h"
#include "latent_coder.h"
#include "sparse.h"

/* What one encode or decode did, for progress output and benchmarks. */
typedef struct sv_codec_stats {
    size_t voxels;       /* SIR voxels in (encode) or out (decode) */
    size_t latents;      /* latent voxels */
    size_t coords_bytes; /* coordinate stream */
    size_t feats_bytes;  /* feature stream */
    size_t file_bytes;   /* the whole .sirz image */
    double net_s;        /* encoder or decoder network */
    double coding_s;     /* entropy coding (both streams) */
    double search_s;     /* encoder effort: the kept-count search (and latent refinement) */
    int enc_tiles;       /* encode: tiles the encoder network ran in (1: one pass) */
    long enc_tile;       /* their size in finest voxels (0: one pass) */
    size_t dec_tiles;    /* tiles the file's decoder runs in (0: one pass) */
    long dec_tile;       /* their size in finest voxels (0: one pass) */
    double dec_need;     /* encode failed as no decoder tile fits max_memory: the memory the smallest needs */
    uint32_t decoded_digest; /* sv_codec_digest of the decoder network's output: the decode
                                that sv_codec_decode made, or the one the encoder measured and
                                chose (effort >= 1; 0 at effort 0, which decodes nothing) */
} sv_codec_stats;

/* The network's input for a SIR: its voxels with t = clamp(d / tau, -1, 1). */
int sv_codec_input(const sv_sir *sir, sv_sparse *t);

/* Compresses sir with model m (which must have CDF tables) on backend be into a
 * malloc'd .sirz image, at rate position rate (0..m->nrates - 1, 0 for a one-rate
 * model; see sv_snc_rate_gains). st may be NULL. Returns 0 or -1. */
int sv_codec_encode(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                    uint8_t **out, size_t *out_n, sv_codec_stats *st);

/* sv_codec_encode with encoder effort (0..SV_CODEC_MAX_EFFORT): from 1 on, the counts the
 * decoder keeps per level (sent in the header) are searched around the true counts, each
 * with and without the face rule and the 6-corner completion (header flags), for the
 * decode closest to sir (the encoder knows the truth; within 2% of the closest, the fewest
 * holes the input does not have win; where the winner still has holes, once more with the
 * island flip, one-pass files only), effort 2 searching wider. The file keeps its size;
 * the decoder is the same one, the flags among its inputs. Every effort sets the closing
 * flag (version 5). Deterministic for a given input, model, effort and device. (Latent
 * refinement, efforts above this, is sv_refine_encode of the trainer's layer.) */
#define SV_CODEC_MAX_EFFORT 2
int sv_codec_encode_effort(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                           int effort, uint8_t **out, size_t *out_n, sv_codec_stats *st);

/* The two halves of sv_codec_encode_effort, for an encoder that changes the latents in
 * between. Analyse: the encoder network on sir; v gets the latents times the rate
 * position's gains (the values rounded into symbols; canonical order), counts the true
 * voxel count of every decoder level. A band whose network would need more than
 * max_memory bytes (0: sv_codec_default_max_memory) runs in tiles (sv_snc_encode_tiled:
 * the same latents); st (may be NULL) gets net_s and the tiles. */
/* The encoder tile sv_codec_analyse uses for sir within max_memory (0: the default): 0
 * for one pass, > 0 a tile; *need gets the memory it needs, more than max_memory when no
 * tile fits (the return is then 0). -1 on an error. */
long sv_codec_encoder_tile(const sv_sir *sir, const sv_snc_model *m, size_t max_memory, double *need);
int sv_codec_analyse(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                     size_t max_memory, sv_sparse *v, size_t counts[SV_SIRZ_MAX_STAGES], sv_codec_stats *st);
/* Pack: v rounded (sv_codec_symbol), the kept counts searched from counts (effort 0..2 as
 * above), both streams coded, the .sirz image malloc'd into *out. st may be NULL.
 * decode_tile: SV_CODEC_TILE_AUTO for a one-pass decode when its estimate fits
 * decode_memory (0: min(max_memory (0: sv_codec_default_max_memory),
 * SV_CODEC_FILE_DECODE_MEMORY)), else
 * the largest decoder tile that does (effort's search then scales every tile's counts
 * alike, each try a tiled decode); 0: one pass; > 0: that tile (a power of two, 64..2048). */
#define SV_CODEC_TILE_AUTO (-1L)
#define SV_CODEC_FILE_DECODE_MEMORY ((size_t)2 << 30) /* the most a file asks of its decoder by default */
#define SV_CODEC_DECODE_HALO 16 /* the halo of a tiled file's decoder tiles, finest voxels (codec.c) */
int sv_codec_pack(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                  const sv_sparse *v, const size_t counts[SV_SIRZ_MAX_STAGES], int effort, size_t max_memory,
                  size_t decode_memory, long decode_tile, uint8_t **out, size_t *out_n, sv_codec_stats *st);

/* A digest of a decoder output (coordinates and values, as sv_snc_decode gives them), so
 * that a test can tell that a file decodes to exactly what its encoder measured. */
uint32_t sv_codec_digest(const sv_sparse *t);

/* The gains and inverse gains (either may be NULL) of rate position rate as a file stores
 * it (the header's fixed-point field). Returns 0 or -1. */
int sv_codec_gains(const sv_snc_model *m, double rate, float *gain, float *igain);

/* sv_codec_analyse (max_memory as there), then change(user, v) (may be NULL; may change
 * the latents in place; 0 or -1), then sv_codec_pack at effort (decode_memory as there,
 * the decoder tile chosen): how a higher layer (latent refinement) works on the latents. */
typedef int (*sv_codec_latents_fn)(void *user, sv_sparse *v);
int sv_codec_encode_with(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                         int effort, size_t max_memory, size_t decode_memory, sv_codec_latents_fn change, void *user,
                         uint8_t **out, size_t *out_n, sv_codec_stats *st);

/* The symbol a scaled latent value is coded as: rounded (ties to even) and clamped. */
int32_t sv_codec_symbol(float v);

/* The rate position a .sirz header's field stands for. */
double sv_codec_rate_of(uint32_t field);

/* Decodes the latents of a .sirz image: its header (hdr), the rounded y_hat times the
 * model's inverse rate gains (float, canonical order: the decoder network's input) and the per-level counts, after checking the image and that it was
 * made with model m. what names the input in errors. Returns 0 or -1. */
int sv_codec_decode_latents(const uint8_t *buf, size_t n, const char *what,
                            const sv_snc_model *m, sv_sirz *hdr, sv_sparse *y_hat,
                            size_t *counts, sv_codec_stats *st);

/* sv_codec_decode_latents for a frame of a sequence: its features predicted from the frame
 * before, ref (NULL: coded alone); keep (may be NULL) gets the frame's latents as coded,
 * the next frame's reference (malloc'd, sv_latent_frame_free; zeroed on failure). */
int sv_codec_decode_latents_ref(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                                const sv_latent_frame *ref, sv_latent_frame *keep, sv_sirz *hdr, sv_sparse *y_hat,
                                size_t *counts, sv_codec_stats *st);

/* Inter-frame coding of a sequence's frame: keep gets the latents of image img (a .sirz
 * coded alone, checked as any); with a reference ref (the frame before's latents), *out
 * gets the image again with its latent positions and features predicted from ref (version 7,
 * malloc'd) when that is smaller, else NULL (the image as it is is the smaller). Returns 0 or -1. */
int sv_codec_predict(const uint8_t *img, size_t n, const char *what, const sv_snc_model *m,
                     const sv_latent_frame *ref, sv_latent_frame *keep, uint8_t **out, size_t *out_n);

/* A tiled file's tile stream (FORMAT_sirz.md "Decoder tiles") checked against its decoded
 * latents y_hat: *rows gets ntiles x stages level counts (malloc'd), one row per tile that
 * holds latents, for sv_snc_decode_tiled. Returns 0 or -1 (errors name what). */
int sv_codec_tile_rows(const sv_sirz *h, const sv_sparse *y_hat, const sv_snc_arch *a, const char *what,
                       size_t **rows, size_t *ntiles);

/* The decoder's peak memory for a header, an upper estimate in bytes from its counts: the
 * candidates of every level (8 per kept voxel of the level above, the finest level with
 * room for the surface completion) at a measured cost per candidate, plus the process's
 * base (PoCL and the model); tiled, one tile's (the header's counts are the largest
 * tile's) and the merged output (the band's voxels, from the tile stream). Known before
 * anything of the header's size is allocated. */
double sv_codec_decode_memory(const sv_sirz *h);

/* The memory a decode may use by default: half of the machine's physical memory. */
size_t sv_codec_default_max_memory(void);

/* Refuses (-1, with the numbers) a .sirz image whose decode would need more than
 * max_memory bytes (0: sv_codec_default_max_memory) by sv_codec_decode_memory, before
 * anything of its size is allocated; 0 when it fits. */
int sv_codec_check_memory(const uint8_t *buf, size_t n, const char *what, size_t max_memory);

/* Decompresses a .sirz image into a SIR (voxels inside the K^3 grid, distances clamped to
 * the band) with model m on backend be. A header whose estimate (sv_codec_decode_memory)
 * exceeds max_memory bytes (0: sv_codec_default_max_memory) is refused up front with the
 * numbers. kept_levels: NULL, or the decoder's kept voxels per level (sv_snc_decode).
 * Returns 0 or -1. */
int sv_codec_decode(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                    const sv_nn_backend *be, size_t max_memory, sv_sir *out, sv_codec_stats *st,
                    sv_sparse *kept_levels);

/* Adds to share[s] the share of the true voxels at stride 2^s (sir's, coarsened by Down)
 * among kept[s] (kept_levels of sv_codec_decode), for s = 0..stages-1. Returns 0 or -1. */
int sv_codec_kept_share(const sv_sir *sir, const sv_sparse *kept, int stages, double *share);

/* sv_codec_decode of a sequence's frame whose features are predicted from ref (the frame
 * before's latents; NULL: coded alone); keep (may be NULL) gets this frame's latents for the
 * next (malloc'd, sv_latent_frame_free; zeroed on failure). */
int sv_codec_decode_ref(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                        const sv_nn_backend *be, size_t max_memory, const sv_latent_frame *ref, sv_latent_frame *keep,
                        sv_sir *out, sv_codec_stats *st, sv_sparse *kept_levels);

struct sv_eval_ref;
/* The surface Chamfer-L1 of a .sirz image's decode (as decompress makes it, by default
 * memory) against ref (sv_eval_ref_new of the input's surface): what rate control and
 * priced refinement measure a file by; an empty decode is INFINITY away. Returns 0 or -1
 * (*err INFINITY). */
int sv_codec_file_error(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                        const sv_nn_backend *be, const struct sv_eval_ref *ref, double *err);

#endif
