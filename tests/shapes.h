/* Procedural test meshes with known geometry, and the example mesh tests are given. */
#ifndef SIRVDB_TEST_SHAPES_H
#define SIRVDB_TEST_SHAPES_H

#include "mesh.h"

/* UV sphere of radius r around the origin (nu segments around, nv from pole to pole),
 * outward oriented, closed. With cap_z < r, faces whose centroid has z > cap_z are left
 * out (an open sphere). */
int shape_sphere(sv_mesh *m, double r, int nu, int nv, double cap_z);

/* Torus around the z axis (major radius R, minor r), outward oriented, closed. */
int shape_torus(sv_mesh *m, double R, double r, int nu, int nv);

/* Axis-aligned box [lo, hi]^3 split into n x n quads per side, outward oriented, closed. */
int shape_box(sv_mesh *m, const double lo[3], const double hi[3], int n);

/* A square in the plane z = z0 over [-s, s]^2 made of 2 n^2 triangles (normal +z). */
int shape_plane(sv_mesh *m, double s, double z0, int n);

/* The example mesh a test is given as its one argument (argv[1]) read into *m: 0, or the
 * exit status to return (2 after a usage line naming prog, 1 after a FAIL line). */
int test_example_mesh(int argc, char **argv, const char *prog, sv_mesh *m);

#endif
