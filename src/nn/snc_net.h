/* The SNC network's forward pass (DESIGN.md, "The SNC network"), written once against the
 * backend interface (nn_backend.h): the network code never knows which backend it is
 * talking to (the C reference kernels or the OpenCL ones).
 *
 * Kernel maps (submanifold neighbours, Down and Up gathers) and the pruning bookkeeping
 * are computed on the host from integer coordinates, so both backends see exactly the
 * same maps; only features live in backend buffers. The layers are taken from the model
 * in sv_snc_layers() order (snc_arch.h), each checked against the kind and shape the
 * forward pass expects. */
#ifndef SIRVDB_SNC_NET_H
#define SIRVDB_SNC_NET_H

#include <stddef.h>
#include <stdint.h>

#include "nn_backend.h"
#include "snc_model.h"
#include "sparse.h"

/* Encoder: MLP(1,w,w), Block, (Down, Block) x stages, MLP(w,w,w).
 * input: n >= 1 voxels at stride 1, 1 channel (t = clamp(d / tau, -1, 1)), any order,
 * no duplicates. y gets the latents at stride 2^stages (coords = unique(input >> 2) for
 * the default model), canonical order, width channels. counts gets the true voxel count
 * of every finer level, finest first: counts[0] = input->n (stride 1), counts[1] = the
 * stride-2 count, ... (stages entries; the default model has 2: k0 and k1). */
int sv_snc_encode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *input,
                  sv_sparse *y, size_t *counts);

/* How far (finest voxels, per axis, a multiple of the latent stride) an input voxel can
 * be from a latent's cell and still change it: the encoder's receptive field (72 for the
 * default model). */
int sv_snc_encoder_reach(const sv_snc_arch *a);

/* sv_snc_encode over cubic tiles of tile finest voxels a side (a multiple of the latent
 * stride; tile <= 0: one pass), each encoded from the input within sv_snc_encoder_reach
 * of it: the same latents and counts, bit for bit, with the network's memory bounded by
 * one tile and its halo. ntiles (may be NULL) gets the tiles encoded. */
int sv_snc_encode_tiled(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *input, long tile,
                        sv_sparse *y, size_t *counts, int *ntiles);

/* The tile sv_snc_encode_tiled needs so that no tile with its halo holds more than about
 * max_voxels input voxels: 0 when the whole input fits in one pass, else the largest
 * power of two >= SV_SNC_MIN_TILE that does; -1 (error recorded) when none does.
 * densest (may be NULL) gets the estimate for the tile returned. */
#define SV_SNC_MIN_TILE 64
long sv_snc_encode_tile(const sv_sparse *input, const sv_snc_arch *a, size_t max_voxels, size_t *densest);

/* Decoder: MLP(w,w,w), Block, (Up, Block, Occ keep top-k) x stages, MLP(w,w,1).
 * y_hat: the rounded latents in canonical order. counts as written by sv_snc_encode
 * (counts[stages - s] is kept after the s-th Up). Then the surface completion: every
 * candidate that is a missing corner of a cube whose kept corners change sign (7 of 8
 * kept) joins, and stride-2 voxels whose children such cubes need are kept after all and
 * the finest stage runs again (at most twice), so a watertight surface does not come out
 * with pits where the occupancy heads dropped a voxel. t_hat gets the kept voxels at
 * stride 1 in candidate order, 1 channel: min(counts[0], candidates) of them plus the
 * completed corners. kept_levels (NULL, or stages tensors): kept_levels[s] gets the
 * coordinates (0 channels) kept at stride 2^s, for measuring the occupancy heads against
 * the true sets (level 1 with the voxels the completion added). flags: 0, or
 * SV_SNC_FACE_RULE (a file's choice, FORMAT_sirz.md): complete cubes whose surface
 * crosses a face also keep the 4 far corners of the cube across it, with up to 4 reruns
 * (closes the flat faces of CAD parts; continues thin and open surfaces too far, so the
 * encoder decides); SV_SNC_CLOSE: up to 4 reruns, then a cube whose kept corners change
 * sign and lack only one gets that corner, extrapolated from the other 7 (the holes no
 * rerun can close: the coarser level dropped the corner's parent); SV_SNC_SIX: the
 * completion takes cubes with 6 of 8 corners kept too, with up to 4 reruns (closes thin
 * CAD parts, bridges thin gaps elsewhere: the encoder decides); SV_SNC_ISLANDS: after
 * the closing, the island flip (sv_snc_islands: half-made bubbles and sheets at the edge
 * of the band removed; the encoder decides). */
#define SV_SNC_FACE_RULE 1u
#define SV_SNC_CLOSE 2u
#define SV_SNC_SIX 4u
#define SV_SNC_ISLANDS 8u
int sv_snc_decode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                  const size_t *counts, unsigned flags, sv_sparse *t_hat, sv_sparse *kept_levels);

/* sv_snc_decode of the same latents and counts for nvar decoder flags at once (t_hat[v]
 * for flags[v], each the same as its own sv_snc_decode): the network runs once up to the
 * completion, which each variant does on its own copies. kept_levels only with nvar 1. */
int sv_snc_decode_variants(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                           const size_t *counts, int nvar, const unsigned *flags, sv_sparse *t_hat,
                           sv_sparse *kept_levels);

/* The tiled decoder (a file's choice, FORMAT_sirz.md "Decoder tiles"): the band in cubic
 * tiles of tile finest voxels (a multiple of the latent stride), each decoded from the
 * latents within halo finest voxels of it (a multiple of the latent stride) with its own
 * counts, keeping its own voxels, so the decoder's memory is one tile's. The decoder's
 * full reach in finest voxels (76 for the default model: its Blocks and the completion). */
int sv_snc_decoder_halo(const sv_snc_arch *a);

/* For the encoder: the true voxel counts of every level (stride 2^s, s = 0..stages-1)
 * within each tile's box widened by halo, for the tiles holding voxels of ijk (n
 * finest voxels, coordinates >= 0) in ascending tile order (x, then y, then z): *counts
 * gets ntiles x stages of them (malloc'd). Returns 0 or -1. */
int sv_snc_tile_counts(const int32_t *ijk, size_t n, const sv_snc_arch *a, long tile, int halo, size_t **counts,
                       size_t *ntiles);

/* The tiles that hold latents of y_hat (*ntiles) and, if densest is not NULL, the most
 * latents any tile's widened box holds. Returns 0 or -1. */
int sv_snc_decode_tiles(const sv_sparse *y_hat, const sv_snc_arch *a, long tile, int halo, size_t *ntiles,
                        size_t *densest);

/* sv_snc_decode tile by tile: counts holds ntiles x stages counts, one row per tile that
 * holds latents in the order of sv_snc_tile_counts (a different number of tiles fails);
 * t_hat gets every tile's own decoded voxels, merged in canonical order. */
int sv_snc_decode_tiled(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat, long tile, int halo,
                        const size_t *counts, size_t ntiles, unsigned flags, sv_sparse *t_hat);

/* The closing step of SV_SNC_CLOSE on a decoded t (canonical order, 1 channel): every
 * cube whose present corners change sign and lack exactly one gets it (extrapolated from
 * the 7, snc_net.c), merged in order. Returns the corners added, or -1. */
long sv_snc_close(sv_sparse *t);

/* The island flip of SV_SNC_ISLANDS on a decoded t (after the closing): the small pieces of
 * one sign at the corners of cubes that still lack a corner are negated (snc_net.c).
 * Returns the voxels flipped, or -1. */
long sv_snc_islands(sv_sparse *t);

/* For tests, how the decoder reruns its finest stage after the completion kept more
 * stride-2 voxels: SV_RERUN_AUTO (the default) only near the added ones unless that is
 * most of them, SV_RERUN_WHOLE over every kept one, SV_RERUN_PARTIAL always only near
 * them. Every mode gives the same output. */
enum { SV_RERUN_AUTO, SV_RERUN_WHOLE, SV_RERUN_PARTIAL };
extern int sv_snc_rerun_mode;

/* y_hat = round(y) in place, ties to even (as torch.round). */
void sv_snc_round(sv_sparse *y);

#endif
