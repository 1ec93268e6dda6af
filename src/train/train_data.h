/* Training data for the SNC network (issue 5): a folder of meshes whose SIRs are built
 * lazily at the resolutions asked for and cached on disk as packed SIRs, and a
 * sampler of random crops with the 48 symmetries of the cube as augmentation.
 *
 * Everything random is drawn from the seed given to each call, so a crop depends only
 * on (seed, dataset, options): a trainer seeding each step with sv_td_hash(seed, step)
 * can resume mid-run without saving any sampler state. */
#ifndef SIRVDB_TRAIN_DATA_H
#define SIRVDB_TRAIN_DATA_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "sir.h"
#include "sparse.h"

#define SV_TD_SYMMETRIES 48 /* 6 axis permutations x 8 sign flips */

typedef struct sv_td_opts {
    const char *cache_dir; /* where the cache files go (created if missing); required */
    double band;           /* B of the SIRs (1.0 as DESIGN.md) */
    int threads;           /* SDF threads, <= 0: default */
    int progress;          /* 1: one stderr line per SIR built */
    int win_min, win_max;  /* crop window side, drawn in [win_min, win_max] (64, 96) */
    size_t min_voxels;     /* a crop with fewer voxels is redrawn (2000) */
    size_t max_voxels;     /* a crop with more shrinks its window (150000) */
    int max_tries;         /* windows drawn per crop before giving up (64) */
    int lru;               /* SIRs held in memory (8) */
} sv_td_opts;

/* Fills o with the defaults above (cache_dir NULL). */
void sv_td_defaults(sv_td_opts *o);

typedef struct sv_dataset sv_dataset;

/* Lists the mesh files (.obj .ply .off .stl) of dir in byte order of their names
 * (subfolders and other files are ignored) and remembers the options (copied, cache_dir
 * too). Fails with a clear error when dir cannot be read or holds no mesh file, or the
 * cache folder cannot be created. Returns 0 or -1. */
int sv_dataset_open(sv_dataset **d, const char *dir, const sv_td_opts *o);

/* Releases everything (NULL is fine). */
void sv_dataset_free(sv_dataset *d);

/* Number of meshes, and the path of mesh i. */
size_t sv_dataset_count(const sv_dataset *d);
const char *sv_dataset_path(const sv_dataset *d, size_t i);

/* The cache file of (mesh i, K): <cache_dir>/<mesh file name>.<content>.k<K>.b<band>.s<v>.sir,
 * <content> a hash of the mesh file's bytes (read once per mesh), so copies share entries. */
int sv_dataset_cache_path(sv_dataset *d, size_t i, int res, char *buf, size_t n);

/* The SIR of mesh i at resolution res: from memory (LRU), else from its cache file when
 * that is present, readable and of this K and band, else built
 * from the mesh and cached (written atomically). What is returned is always what the
 * cache file holds, so a built SIR and a re-read one are identical. The pointer stays
 * valid until the next call on d. Returns 0 or -1 (errors name the mesh). */
int sv_dataset_sir(sv_dataset *d, size_t i, int res, const sv_sir **out);

/* SIRs built (not found in the cache) since the dataset was opened. */
size_t sv_dataset_builds(const sv_dataset *d);

/* Builds (or finds) every cache file for the resolutions res[0..nres-1], with progress
 * lines when o->progress is set. Returns 0 or -1. */
int sv_dataset_prepare(sv_dataset *d, const int *res, int nres);

/* Maps a point of a cube of side w ([0, w)^3) under symmetry sym in [0, 48): axis
 * permutation sym / 8 (one of the 6), then flip x -> w - 1 - x of axis a when bit a of
 * sym % 8 is set. sym 0 is the identity. Every one maps the grid onto itself exactly. */
void sv_td_symmetry(int sym, int w, const int32_t in[3], int32_t out[3]);

/* The crop of s inside the window [lo, lo + w)^3 (grid indices), moved to [0, w)^3,
 * mapped by symmetry sym, translated by offset, in canonical order, with 1 channel
 * t = clamp(d / tau, -1, 1). Returns 0 or -1. */
int sv_td_crop(const sv_sir *s, const int32_t lo[3], int w, int sym, const int32_t offset[3],
               sv_sparse *out);

/* What sv_dataset_sample drew. */
typedef struct sv_crop_info {
    size_t mesh;       /* index into the dataset */
    int res;           /* K */
    int window;        /* side w (clamped to K, shrunk for max_voxels) */
    int32_t lo[3];     /* the window's corner in the SIR's grid */
    int sym;           /* symmetry in [0, 48) */
    int32_t offset[3]; /* translation added after the symmetry (multiples of 4) */
    int tries;         /* windows drawn (1: the first was good) */
    size_t band;       /* voxels of the whole SIR the crop came from */
} sv_crop_info;

/* One training crop drawn from seed: a mesh (uniform), a K from res[0..nres-1]
 * (uniform), a window side in [win_min, win_max] rounded to a multiple of 4 and clamped
 * to K, centred near a random voxel of the SIR with its corner at a multiple of 4 (so
 * the 1/4-resolution latent cells stay those of the full grid), redrawn until it holds at
 * least min_voxels (a mesh that never does is left for another), shrunk until it holds at
 * most max_voxels, then a random symmetry and a random offset in {0, 4, ..., 28}^3.
 * The same seed gives the same crop. info may be NULL. Returns 0 or -1. */
int sv_dataset_sample(sv_dataset *d, const int *res, int nres, uint64_t seed, sv_sparse *crop,
                      sv_crop_info *info);

/* A 64-bit mix of (seed, n): the seed of step n of a run. */
uint64_t sv_td_hash(uint64_t seed, uint64_t n);

#endif
