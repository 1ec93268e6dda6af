/* Small exact geometric primitives in double precision. */
#ifndef SIRVDB_GEOM_H
#define SIRVDB_GEOM_H

/* Which part of a triangle a closest point lies on. */
enum sv_feature {
    SV_FEAT_FACE = 0,
    SV_FEAT_EDGE0 = 1, /* edge a-b */
    SV_FEAT_EDGE1 = 2, /* edge b-c */
    SV_FEAT_EDGE2 = 3, /* edge c-a */
    SV_FEAT_VERT0 = 4, /* a */
    SV_FEAT_VERT1 = 5, /* b */
    SV_FEAT_VERT2 = 6  /* c */
};

/* Squared distance from p to triangle abc; writes the closest point and its feature. */
double sv_point_tri_d2(const double p[3], const double a[3], const double b[3], const double c[3],
                       double closest[3], int *feature);

#endif
