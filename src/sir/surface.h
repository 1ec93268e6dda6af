/* A surface file (mesh or .vdb level set) to and from a SIR: the one place the codec's
 * command line, the trainer's cache and the public API turn files into narrow bands and
 * decoded bands back into files. */
#ifndef SIRVDB_SURFACE_H
#define SIRVDB_SURFACE_H

#include <stddef.h>

#include "mesh.h"
#include "sdf.h"
#include "sir.h"

/* The SIR of a mesh (.obj .ply .off .stl) or a .vdb level set, with the options of o
 * (o->res 0: the default K, or a .vdb of ours at its own K). A .vdb made by sirvdb at that
 * K is taken as it is; any other level set is resampled through its zero surface.
 * *nverts gets the mesh's vertex count (0 for a .vdb; may be NULL). Returns 0 or -1. */
int sv_surface_to_sir(const char *path, const sv_sdf_opts *o, sv_sir *sir, size_t *nverts);

/* The surface of a mesh file, or the zero surface of a .vdb level set, checked usable
 * (what an error is measured against). Returns 0 or -1. */
int sv_surface_read(const char *path, sv_mesh *m);

/* The mesh of a SIR by sparse marching cubes, in the input's coordinates. */
int sv_sir_mesh(const sv_sir *s, sv_mesh *m);

/* How a .vdb output is written: half_width > 0 rebuilds a standard level set of that half
 * width in voxels with OpenVDB's tools (0: our band as it is); grid_name NULL: "surface". */
typedef struct sv_vdb_out {
    double half_width;
    const char *grid_name;
} sv_vdb_out;

/* Writes a SIR as a level set (.vdb, as vo says; vo may be NULL) or its mesh (.obj .ply
 * .stl), by the extension; *faces (may be NULL) gets the mesh's face count (0 for a .vdb).
 * An empty surface is an error. Returns 0 or -1. */
int sv_sir_write(const char *path, const sv_sir *s, const sv_vdb_out *vo, size_t *faces);

#endif
