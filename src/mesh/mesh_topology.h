/* Edge topology of a triangle mesh, for `sirvdb info`: boundary and non-manifold edges,
 * watertightness. Vertices at exactly equal positions count as one (mesh readers may
 * duplicate the vertices of non-manifold faces). O(n log n): everything is sorted. */
#ifndef SIRVDB_MESH_TOPOLOGY_H
#define SIRVDB_MESH_TOPOLOGY_H

#include <stddef.h>

#include "mesh.h"

typedef struct sv_topology {
    size_t positions;         /* distinct vertex positions among referenced vertices */
    size_t degenerate_faces;  /* faces with two corners at one position (no edges counted) */
    size_t edges;             /* distinct edges of the other faces */
    size_t boundary_edges;    /* edges of exactly one face */
    size_t nonmanifold_edges; /* edges of three or more faces */
    int watertight;           /* at least one edge, none boundary, none non-manifold */
} sv_topology;

/* Computes the topology of m, which must pass sv_mesh_validate. */
int sv_mesh_topology(const sv_mesh *m, sv_topology *t);

#endif
