#include "mesh_topology.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"

typedef struct {
    float p[3];
    uint32_t v;
} vkey;

static int cmp_vkey(const void *pa, const void *pb)
{
    const vkey *a = pa, *b = pb;
    for (int k = 0; k < 3; k++) {
        if (a->p[k] < b->p[k]) return -1;
        if (a->p[k] > b->p[k]) return 1;
    }
    return 0;
}

static int cmp_u64(const void *pa, const void *pb)
{
    uint64_t a = *(const uint64_t *)pa, b = *(const uint64_t *)pb;
    return (a > b) - (a < b);
}

int sv_mesh_topology(const sv_mesh *m, sv_topology *t)
{
    memset(t, 0, sizeof *t);
    size_t nv = m->nverts, nf = m->nfaces;
    vkey *keys = malloc((nv ? nv : 1) * sizeof *keys);
    uint32_t *weld = malloc((nv ? nv : 1) * sizeof *weld);
    uint8_t *used = calloc(nv ? nv : 1, 1);
    uint64_t *edges = malloc((nf ? 3 * nf : 1) * sizeof *edges);
    int rc = -1;
    if (!keys || !weld || !used || !edges) {
        sv_fail("out of memory for the topology of %zu faces", nf);
        goto done;
    }

    /* Weld: sort positions, give each run of equal ones the id of its first vertex.
     * Comparing floats (not bits) makes -0 and +0 one position. */
    for (size_t v = 0; v < nv; v++) {
        memcpy(keys[v].p, m->verts + 3 * v, sizeof keys[v].p);
        keys[v].v = (uint32_t)v;
    }
    qsort(keys, nv, sizeof *keys, cmp_vkey);
    for (size_t i = 0; i < nv; i++) {
        int same = i > 0 && cmp_vkey(&keys[i - 1], &keys[i]) == 0;
        weld[keys[i].v] = same ? weld[keys[i - 1].v] : keys[i].v;
    }

    size_t ne = 0;
    for (size_t f = 0; f < nf; f++) {
        uint32_t c[3];
        for (int k = 0; k < 3; k++) {
            c[k] = weld[m->faces[3 * f + k]];
            used[c[k]] = 1;
        }
        if (c[0] == c[1] || c[1] == c[2] || c[2] == c[0]) {
            t->degenerate_faces++;
            continue;
        }
        for (int k = 0; k < 3; k++) {
            uint64_t a = c[k], b = c[(k + 1) % 3];
            edges[ne++] = a < b ? a << 32 | b : b << 32 | a;
        }
    }
    for (size_t v = 0; v < nv; v++) t->positions += used[v];

    /* Equal edges are adjacent once sorted; each run is one edge used run-length times. */
    qsort(edges, ne, sizeof *edges, cmp_u64);
    for (size_t i = 0; i < ne;) {
        size_t j = i + 1;
        while (j < ne && edges[j] == edges[i]) j++;
        t->edges++;
        if (j - i == 1) t->boundary_edges++;
        else if (j - i > 2) t->nonmanifold_edges++;
        i = j;
    }
    t->watertight = t->edges > 0 && t->boundary_edges == 0 && t->nonmanifold_edges == 0;
    rc = 0;
done:
    free(keys);
    free(weld);
    free(used);
    free(edges);
    return rc;
}
