/* Mesh -> sparse SDF (Eq. 1 of the paper): exact signed distances on the grid points
 * within tau of the surface, found coarse to fine without any dense K^3 array. */
#ifndef SIRVDB_SDF_H
#define SIRVDB_SDF_H

#include "mesh.h"
#include "sir.h"

/* How the inside/outside sign of a distance is decided. */
typedef enum sv_sign_method {
    SV_SIGN_PSEUDONORMAL = 0, /* angle-weighted pseudo-normal of the closest feature */
    SV_SIGN_RAYS = 1,         /* ray parity along three directions, majority vote */
    SV_SIGN_WINDING = 2,      /* generalised winding number, |w| > 0.5 is inside */
    SV_SIGN_COUNT
} sv_sign_method;

typedef struct sv_sdf_opts {
    int res;          /* K, in [SV_RES_MIN, SV_RES_MAX] */
    double band;      /* B > 0 */
    sv_sign_method sign;
    int trim_open;    /* drop points past open boundaries (no skirts); off: the plain band */
    int threads;      /* <= 0: default */
    int progress;     /* 1: print a percentage on stderr while working (for terminals) */
    const sv_norm *norm; /* NULL: the mesh's own normalisation; else this one (a sequence's
                            shared grid), whose box must hold the mesh */
} sv_sdf_opts;

/* Statistics of one conversion, for progress output and benchmarks. */
typedef struct sv_sdf_stats {
    size_t cells_tested; /* cells at all levels whose distance was bounded */
    size_t points_tested; /* finest-level grid points whose exact distance was computed */
    size_t faces_reoriented; /* faces turned to agree with their neighbours (any orientation in) */
} sv_sdf_stats;

/* The name of a sign method ("pseudonormal", "rays", "winding"). */
const char *sv_sign_name(sv_sign_method m);

/* Parses a sign method name; returns -1 if unknown. */
int sv_sign_parse(const char *name);

/* Fills opts with the defaults (K = 256, B = 1, pseudo-normal sign, trimming, all threads,
 * the mesh's own normalisation). */
void sv_sdf_defaults(sv_sdf_opts *opts);

/* Converts a validated mesh (input coordinates) to its SIR. stats may be NULL. */
int sv_mesh_to_sir(const sv_mesh *m, const sv_sdf_opts *opts, sv_sir *out, sv_sdf_stats *stats);

/* The mesh normalised into [-0.995, 0.995]^3 as the SDF sees it (float vertices, the
 * same rounding as sv_mesh_to_sir, for brute-force references in tests). */
int sv_mesh_normalised(const sv_mesh *m, const sv_norm *n, sv_mesh *out);

#endif
