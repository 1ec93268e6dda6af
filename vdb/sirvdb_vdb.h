/* The only interface to OpenVDB: reading and writing float level sets as plain arrays.
 * Implemented in C++17 (sirvdb_vdb.cpp); callable from C. Errors go through sv_fail. */
#ifndef SIRVDB_VDB_H
#define SIRVDB_VDB_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A level set as active voxels: index coordinates and world-unit signed distances. */
typedef struct sv_levelset {
    size_t n;          /* active voxel count */
    int32_t *ijk;      /* 3 * n index coordinates, sorted by (i, j, k) */
    float *value;      /* n signed distances in world units, negative inside */
    double xform[12];  /* index -> world affine map, row-major 3x4: w = M[:, :3] * ijk + M[:, 3] */
    double voxel_size; /* world length of one voxel edge (uniform scale) */
    double background; /* the grid's background value (outside distance, world units) */
    char name[64];     /* grid name */
    /* sirvdb metadata: set by mesh2vdb, present on read only if has_meta is 1 */
    int has_meta;
    double center[3], scale; /* the normalisation of DESIGN.md */
    int res;                 /* K */
    double band;             /* B: tau = B * sqrt(3) * h */
    char version[32];        /* tool version that wrote it */
    /* writing only: > 0 rebuilds the grid as a standard level set of this half width in
     * voxels with OpenVDB's own tools (tools::levelSetRebuild from the zero crossing), so
     * the distances are those of a narrow band of W voxels each side; 0 writes the voxels
     * as given */
    double half_width;
} sv_levelset;

/* Writes ls as one FloatGrid of class GRID_LEVEL_SET (background, signed flood fill,
 * metadata when has_meta) to path, through a temporary file renamed into place.
 * The transform must be a uniform scale plus a translation (voxel_size equal to the scale);
 * fails on duplicate coordinates, non-finite values or a background that is not positive.
 * Values and the transform are stored exactly (32-bit floats, no half-float saving). */
int sv_vdb_write(const char *path, const sv_levelset *ls);

/* Reads the first float grid of a .vdb file (or the one named grid_name, if not NULL).
 * After sv_vdb_isolate(exe) the parse runs in a child process with memory and CPU limits
 * (src/sir/vdb_isolate.c: a hostile file cannot take this process down); otherwise, and in
 * sv_vdb_read_direct, in this process, trusting OpenVDB with the file.
 * "First" is in OpenVDB's own grid order (sorted by name, as vdb_print lists them).
 * Fails with a clear error if the file is not a .vdb, has no float grid, or the grid is
 * not a level set (class GRID_LEVEL_SET, or GRID_UNKNOWN with a positive background),
 * or its transform is not affine, or it has active tiles (a narrow band never does).
 * has_meta is 1 only if all five sirvdb metadata keys are present. */
int sv_vdb_read(const char *path, const char *grid_name, sv_levelset *ls);
int sv_vdb_read_direct(const char *path, const char *grid_name, sv_levelset *ls);

/* From now on sv_vdb_read and sv_vdb_list parse files in `exe __vdb-helper ...` (the
 * sirvdb binary, whose main hands that to sv_vdb_helper_main); NULL: in this process. */
void sv_vdb_isolate(const char *exe);

/* The child's side of the isolated reader: argv = {"__vdb-helper", "read"|"list", PATH,
 * GRID|-|MAX}; writes the answer to standard output. Returns the exit status. */
int sv_vdb_helper_main(int argc, char **argv);

/* The value (active or not) at index ijk of the grid sv_vdb_read(path, NULL, ...) would
 * read: inactive voxels give +background outside and -background inside. */
int sv_vdb_sample_value(const char *path, const int32_t ijk[3], float *out);

/* One grid's description, for `sirvdb info`. */
typedef struct sv_vdb_grid_info {
    char name[64], grid_class[32], value_type[32];
    double voxel_size[3];
    uint64_t active_voxels;
    double background;
    double band_voxels; /* background / voxel size (half band width in voxels) */
    char meta[512];     /* sirvdb metadata as "key=value ..." or "" */
} sv_vdb_grid_info;

/* Lists up to max grids of a .vdb file into info; returns the count or -1 (isolated as
 * sv_vdb_read; _direct: in this process). */
int sv_vdb_list(const char *path, sv_vdb_grid_info *info, int max);
int sv_vdb_list_direct(const char *path, sv_vdb_grid_info *info, int max);

/* Frees the arrays of ls and zeroes it. */
void sv_levelset_free(sv_levelset *ls);

#ifdef __cplusplus
}
#endif
#endif
