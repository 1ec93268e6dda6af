/* checkkernels: the kernel maps and every layer kernel, forward and backward, on voxel
 * sets of several sizes; the worst error per kernel. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "checkkernels.h"
#include "clock.h"
#include "error.h"
#include "nn_grad_maps.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"

/* ---- the checks: one entry per kernel, worst error over all sizes ---- */


kcase cases[] = {
    {K_SCONV, 16, 16, "sconv3 16->16", 0}, {K_SCONV, 1, 16, "sconv3 1->16", 0},
    {K_SCONV, 16, 1, "sconv3 16->1", 0},   {K_SCONV, 1, 1, "sconv3 1->1", 0},
    {K_SCONV, 3, 5, "sconv3 3->5", 0},     {K_LIN, 16, 16, "lin 16->16", 0},
    {K_LIN, 1, 16, "lin 1->16", 0},        {K_LIN, 16, 1, "lin 16->1", 0},
    {K_LIN, 3, 5, "lin 3->5", 0},          {K_RELU, 16, 16, "relu", 0},
    {K_ADD, 16, 16, "add (residual)", 0},
    {K_DOWN, 16, 16, "down 16->16", 0},    {K_DOWN, 3, 5, "down 3->5", 0},
    {K_UP, 16, 16, "up 16->16", 0},        {K_UP, 3, 5, "up 3->5", 0},
};
#define NCASES (sizeof cases / sizeof cases[0])
const size_t ncases = NCASES;


/* Runs one case on the set's maps with fresh random data: returns the error. */
static double run_case(const kcase *kc, const maps *mp)
{
    const int32_t *kmap = mp->kmap;
    cl_mem dmap = mp->dkmap;
    size_t n = mp->n, cin = (size_t)kc->cin, cout = (size_t)kc->cout;
    size_t nw = kc->op == K_SCONV ? 27 * cin * cout : kc->op >= K_DOWN ? 8 * cin * cout : cin * cout;
    size_t n_out = kc->op == K_DOWN ? mp->nd : kc->op == K_UP ? 8 * n : n;
    size_t nin = n * cin, nout = n_out * cout;
    float *x = malloc((nin ? nin : 1) * sizeof *x), *x2 = malloc((nin ? nin : 1) * sizeof *x);
    float *w = malloc(nw * sizeof *w), *b = malloc(cout * sizeof *b);
    float *want = malloc((nout ? nout : 1) * sizeof *want), *got = malloc((nout ? nout : 1) * sizeof *got);
    float *mag = malloc((nout ? nout : 1) * sizeof *mag);
    float *ax = malloc((nin ? nin : 1) * sizeof *ax), *aw = malloc(nw * sizeof *aw), *ab = malloc(cout * sizeof *ab);
    if (!x || !x2 || !w || !b || !want || !got || !mag || !ax || !aw || !ab) {
        printf("FAIL out of memory\n");
        exit(1);
    }
    fill(x, nin, 2.0f);
    fill(x2, nin, 2.0f);
    fill(w, nw, 1.0f / sqrtf((float)(kc->op == K_SCONV ? 27 * cin : kc->op == K_DOWN ? 8 * cin : cin)));
    fill(b, cout, 0.1f);
    absv(ax, x, nin), absv(aw, w, nw), absv(ab, b, cout);
    cl_mem dx = upload(x, nin * 4), dx2 = upload(x2, nin * 4), dw = upload(w, nw * 4);
    cl_mem db = upload(b, cout * 4), dout = scratch(nout * 4);
    int rc = 0;
    switch (kc->op) {
    case K_SCONV:
        sv_ref_sconv3(kmap, n, x, kc->cin, w, b, kc->cout, want);
        sv_ref_sconv3(kmap, n, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_sconv3(&nn, dmap, n, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    case K_LIN:
        sv_ref_lin(n, x, kc->cin, w, b, kc->cout, want);
        sv_ref_lin(n, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_lin(&nn, n, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    case K_RELU:
        sv_ref_relu(nin, x, want);
        absv(mag, x, nin);
        rc = sv_cl_relu(&nn, nin, dx, dout);
        break;
    case K_ADD:
        sv_ref_add(nin, x, x2, want);
        for (size_t i = 0; i < nin; i++) mag[i] = fabsf(x[i]) + fabsf(x2[i]);
        rc = sv_cl_add(&nn, nin, dx, dx2, dout);
        break;
    case K_DOWN:
        sv_ref_down(mp->down, n_out, x, kc->cin, w, b, kc->cout, want);
        sv_ref_down(mp->down, n_out, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_down(&nn, mp->ddown, n_out, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    case K_UP:
        sv_ref_up(mp->up, n_out, x, kc->cin, w, b, kc->cout, want);
        sv_ref_up(mp->up, n_out, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_up(&nn, mp->dup, n_out, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    }
    double e = INFINITY;
    CHECK(rc == 0, "%s n=%zu: %s", kc->name, n, sv_last_error());
    if (rc == 0) {
        download(dout, got, nout * 4);
        e = max_err(got, want, mag, nout);
    }
    clReleaseMemObject(dx), clReleaseMemObject(dx2), clReleaseMemObject(dw);
    clReleaseMemObject(db), clReleaseMemObject(dout);
    free(x), free(x2), free(w), free(b), free(want), free(got), free(mag), free(ax), free(aw), free(ab);
    return e;
}

/* ---- the backward kernels (src/opencl/nn_cl_bwd.c against src/nn/nn_ref_bwd.c) ---- */


bcase bcases[] = {
    {B_SCONV_DATA, 16, 16, "sconv3 16->16 d_in", TOL, 0},
    {B_SCONV_DATA, 16, 1, "sconv3 16->1 d_in", TOL, 0},
    {B_SCONV_DATA, 3, 5, "sconv3 3->5 d_in", TOL, 0},
    {B_SCONV_W, 16, 16, "sconv3 16->16 d_w", TOL_RED, 0},
    {B_SCONV_W, 1, 16, "sconv3 1->16 d_w", TOL_RED, 0},
    {B_SCONV_W, 3, 5, "sconv3 3->5 d_w", TOL_RED, 0},
    {B_LIN_DATA, 16, 16, "lin 16->16 d_in", TOL, 0},
    {B_LIN_DATA, 16, 1, "lin 16->1 d_in", TOL, 0},
    {B_LIN_DATA, 1, 16, "lin 1->16 d_in", TOL, 0},
    {B_LIN_DATA, 3, 5, "lin 3->5 d_in", TOL, 0},
    {B_LIN_W, 16, 16, "lin 16->16 d_w", TOL_RED, 0},
    {B_LIN_W, 1, 16, "lin 1->16 d_w", TOL_RED, 0},
    {B_LIN_W, 16, 1, "lin 16->1 d_w", TOL_RED, 0},
    {B_LIN_W, 3, 5, "lin 3->5 d_w", TOL_RED, 0},
    {B_RELU, 16, 16, "relu d_in", 0.0, 0},
    {B_DOWN_DATA, 16, 16, "down 16->16 d_in", TOL, 0},
    {B_DOWN_DATA, 3, 5, "down 3->5 d_in", TOL, 0},
    {B_DOWN_W, 16, 16, "down 16->16 d_w", TOL_RED, 0},
    {B_DOWN_W, 3, 5, "down 3->5 d_w", TOL_RED, 0},
    {B_UP_DATA, 16, 16, "up 16->16 d_in", TOL, 0},
    {B_UP_DATA, 3, 5, "up 3->5 d_in", TOL, 0},
    {B_UP_W, 16, 16, "up 16->16 d_w", TOL_RED, 0},
    {B_UP_W, 3, 5, "up 3->5 d_w", TOL_RED, 0},
    {B_BIAS, 1, 16, "bias 16 d_b", TOL_RED, 0},
    {B_BIAS, 1, 5, "bias 5 d_b", TOL_RED, 0},
    {B_BIAS, 1, 1, "bias 1 d_b", TOL_RED, 0},
};
#define NBCASES (sizeof bcases / sizeof bcases[0])
const size_t nbcases = NBCASES;

/* Runs one backward case with fresh random data: returns the error. The forward's
 * input rows (nx), its output rows (ng, whose gradient is given) and the result's size
 * follow from the op; mag is the reference run on |inputs| (the sum of |terms|). */
static double run_bwd_case(const bcase *bc, const maps *mp)
{
    size_t n = mp->n, cin = (size_t)bc->cin, cout = (size_t)bc->cout;
    size_t taps = bc->op <= B_SCONV_W ? 27 : bc->op >= B_DOWN_DATA && bc->op <= B_UP_W ? 8 : 1;
    size_t nx = n, ng = bc->op == B_DOWN_DATA || bc->op == B_DOWN_W ? mp->nd
                      : bc->op == B_UP_DATA || bc->op == B_UP_W || bc->op == B_BIAS ? 8 * n : n;
    if (bc->op == B_RELU) cin = cout = 1, nx = ng = 16 * n;
    int data = bc->op == B_SCONV_DATA || bc->op == B_LIN_DATA || bc->op == B_DOWN_DATA ||
               bc->op == B_UP_DATA || bc->op == B_RELU;
    size_t nw = taps * cin * cout;
    size_t nres = bc->op == B_BIAS ? cout : data ? nx * cin : nw;
    float *x = alloc_f(nx * cin), *g = alloc_f(ng * cout), *w = alloc_f(nw);
    float *ax = alloc_f(nx * cin), *ag = alloc_f(ng * cout), *aw = alloc_f(nw);
    float *want = alloc_f(nres), *got = alloc_f(nres), *mag = alloc_f(nres);
    fill(x, nx * cin, 2.0f);
    fill(g, ng * cout, 1.0f);
    fill(w, nw, 1.0f / sqrtf((float)(taps * cin)));
    if (bc->op == B_RELU) /* exact zeros of both signs: the edge of x > 0 */
        for (size_t i = 0; i < nx; i += 7) x[i] = (i / 7) % 2 ? 0.0f : -0.0f;
    absv(ax, x, nx * cin), absv(ag, g, ng * cout), absv(aw, w, nw);
    /* Up: knock out about one child in eight (as if pruned), so that the -1 path runs */
    int32_t *children = mp->children;
    cl_mem dchildren = mp->dchildren;
    if (bc->op == B_UP_DATA || bc->op == B_UP_W) {
        children = malloc(n * 8 * sizeof *children);
        if (!children) exit(1);
        for (size_t i = 0; i < n * 8; i++) children[i] = rnd64() % 8 ? mp->children[i] : -1;
        dchildren = upload(children, n * 8 * sizeof *children);
    }
    cl_mem dx = upload(x, nx * cin * 4), dg = upload(g, ng * cout * 4), dw = upload(w, nw * 4);
    cl_mem dres = scratch(nres * 4);
    int rc = 0, ci = bc->cin, co = bc->cout;
    switch (bc->op) {
    case B_SCONV_DATA:
        sv_ref_sconv3_bwd_data(mp->kmap, n, g, ci, w, co, want);
        sv_ref_sconv3_bwd_data(mp->kmap, n, ag, ci, aw, co, mag);
        rc = sv_cl_sconv3_bwd_data(&nnb, mp->dkmap, n, dg, ci, dw, co, dres);
        break;
    case B_SCONV_W:
        sv_ref_sconv3_bwd_weight(mp->kmap, n, x, ci, g, co, want);
        sv_ref_sconv3_bwd_weight(mp->kmap, n, ax, ci, ag, co, mag);
        rc = sv_cl_sconv3_bwd_weight(&nnb, mp->dkmap, n, dx, ci, dg, co, dres);
        break;
    case B_LIN_DATA:
        sv_ref_lin_bwd_data(n, g, ci, w, co, want);
        sv_ref_lin_bwd_data(n, ag, ci, aw, co, mag);
        rc = sv_cl_lin_bwd_data(&nnb, n, dg, ci, dw, co, dres);
        break;
    case B_LIN_W:
        sv_ref_lin_bwd_weight(n, x, ci, g, co, want);
        sv_ref_lin_bwd_weight(n, ax, ci, ag, co, mag);
        rc = sv_cl_lin_bwd_weight(&nnb, n, dx, ci, dg, co, dres);
        break;
    case B_RELU:
        sv_ref_relu_bwd(nx, x, g, want);
        absv(mag, g, nx);
        rc = sv_cl_relu_bwd(&nnb, nx, dx, dg, dres);
        break;
    case B_DOWN_DATA:
        sv_ref_down_bwd_data(mp->inv, n, g, ci, w, co, want);
        sv_ref_down_bwd_data(mp->inv, n, ag, ci, aw, co, mag);
        rc = sv_cl_down_bwd_data(&nnb, mp->dinv, n, dg, ci, dw, co, dres);
        break;
    case B_DOWN_W:
        sv_ref_down_bwd_weight(mp->down, mp->nd, x, ci, g, co, want);
        sv_ref_down_bwd_weight(mp->down, mp->nd, ax, ci, ag, co, mag);
        rc = sv_cl_down_bwd_weight(&nnb, mp->ddown, mp->nd, dx, ci, dg, co, dres);
        break;
    case B_UP_DATA:
        sv_ref_up_bwd_data(children, n, g, ci, w, co, want);
        sv_ref_up_bwd_data(children, n, ag, ci, aw, co, mag);
        rc = sv_cl_up_bwd_data(&nnb, dchildren, n, dg, ci, dw, co, dres);
        break;
    case B_UP_W:
        sv_ref_up_bwd_weight(children, n, x, ci, g, co, want);
        sv_ref_up_bwd_weight(children, n, ax, ci, ag, co, mag);
        rc = sv_cl_up_bwd_weight(&nnb, dchildren, n, dx, ci, dg, co, dres);
        break;
    case B_BIAS:
        sv_ref_bias_bwd(ng, g, co, want);
        sv_ref_bias_bwd(ng, ag, co, mag);
        rc = sv_cl_bias_bwd(&nnb, ng, dg, co, dres);
        break;
    }
    double e = INFINITY;
    CHECK(rc == 0, "%s n=%zu: %s", bc->name, n, sv_last_error());
    if (rc == 0) {
        download(dres, got, nres * 4);
        e = max_err(got, want, mag, nres);
    }
    if (children != mp->children) {
        free(children);
        clReleaseMemObject(dchildren);
    }
    clReleaseMemObject(dx), clReleaseMemObject(dg), clReleaseMemObject(dw), clReleaseMemObject(dres);
    free(x), free(g), free(w), free(ax), free(ag), free(aw), free(want), free(got), free(mag);
    return e;
}

/* Builds the backward maps of mp and checks them against the forward maps. */
static void bwd_maps(maps *mp)
{
    size_t n = mp->n, bad = 0;
    mp->inv = malloc(n * 2 * sizeof *mp->inv);
    mp->children = malloc(n * 8 * sizeof *mp->children);
    if (!mp->inv || !mp->children) exit(1);
    CHECK(sv_down_inverse(mp->down, mp->nd, n, mp->inv) == 0, "down inverse n=%zu: %s", n, sv_last_error());
    CHECK(sv_up_children(mp->up, 8 * n, n, mp->children) == 0, "up children n=%zu: %s", n, sv_last_error());
    for (size_t j = 0; j < n; j++) {
        int32_t o = mp->inv[2 * j], c = mp->inv[2 * j + 1];
        bad += o < 0 || (size_t)o >= mp->nd || c < 0 || c > 7 ||
               mp->down[(size_t)o * 8 + (size_t)c] != (int32_t)j;
        for (int t = 0; t < 8; t++) {
            int32_t u = mp->children[j * 8 + (size_t)t];
            bad += u < 0 || (size_t)u >= 8 * n || mp->up[2 * (size_t)u] != (int32_t)j ||
                   mp->up[2 * (size_t)u + 1] != t;
        }
    }
    CHECK(bad == 0, "n=%zu: %zu wrong entries in the backward maps", n, bad);
    mp->dinv = upload(mp->inv, n * 2 * sizeof *mp->inv);
    mp->dchildren = upload(mp->children, n * 8 * sizeof *mp->children);
}

/* The kernel map against binary search in the sorted coordinates. */
static size_t kmap_mismatches(const sv_sparse *t, const int32_t *kmap)
{
    size_t bad = 0;
    for (size_t i = 1; i < t->n; i++)
        if (sv_coord_cmp(t->coords + 3 * (i - 1), t->coords + 3 * i) >= 0) bad++;
    for (size_t i = 0; i < t->n; i++)
        for (int k = 0; k < 27; k++) {
            int32_t q[3] = {t->coords[3 * i] + k / 9 - 1, t->coords[3 * i + 1] + k / 3 % 3 - 1,
                            t->coords[3 * i + 2] + k % 3 - 1};
            size_t lo = 0, hi = t->n;
            while (lo < hi) {
                size_t mid = (lo + hi) / 2;
                if (sv_coord_cmp(t->coords + 3 * mid, q) < 0) lo = mid + 1;
                else hi = mid;
            }
            int32_t want = lo < t->n && !sv_coord_cmp(t->coords + 3 * lo, q) ? (int32_t)lo : -1;
            bad += kmap[i * 27 + k] != want;
        }
    return bad;
}

static int32_t floor2(int32_t v) { return (int32_t)floor((double)v / 2.0); }

/* The Down map: outputs strictly increasing, each the parent of the children it lists
 * at their offsets, and every input listed exactly once. */
static size_t down_mismatches(const sv_sparse *t, const int32_t *oc, size_t nd, const int32_t *map)
{
    size_t bad = 0;
    int *seen = calloc(t->n ? t->n : 1, sizeof *seen);
    for (size_t o = 0; o < nd; o++) {
        if (o > 0 && sv_coord_cmp(oc + 3 * (o - 1), oc + 3 * o) >= 0) bad++;
        int any = 0;
        for (int c = 0; c < 8; c++) {
            int32_t j = map[o * 8 + (size_t)c];
            if (j < 0) continue;
            if ((size_t)j >= t->n) { bad++; continue; }
            any = 1;
            seen[j]++;
            const int32_t *x = t->coords + 3 * (size_t)j;
            for (int d = 0; d < 3; d++)
                bad += x[d] != 2 * oc[3 * o + d] + ((c >> d) & 1) || floor2(x[d]) != oc[3 * o + d];
        }
        bad += !any;
    }
    for (size_t i = 0; i < t->n; i++) bad += seen[i] != 1;
    free(seen);
    return bad;
}

/* The Up map: 8n outputs strictly increasing, each 2 * parent + offset. */
static size_t up_mismatches(const sv_sparse *t, const int32_t *oc, const int32_t *map)
{
    size_t bad = 0;
    for (size_t o = 0; o < 8 * t->n; o++) {
        if (o > 0 && sv_coord_cmp(oc + 3 * (o - 1), oc + 3 * o) >= 0) bad++;
        int32_t p = map[2 * o], c = map[2 * o + 1];
        if (p < 0 || (size_t)p >= t->n || c < 0 || c > 7) { bad++; continue; }
        for (int d = 0; d < 3; d++) bad += oc[3 * o + d] != 2 * t->coords[3 * (size_t)p + d] + ((c >> d) & 1);
    }
    return bad;
}

void check_layers(void)
{
    static const size_t sizes[] = {1, 7, 1000, 20000};
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        size_t n = sizes[s];
        sv_sparse set;
        CHECK(make_set(n, &set, 1) == 0, "set of %zu: %s", n, sv_last_error());
        if (!set.coords) continue;
        int32_t *kmap = malloc(n * 27 * sizeof *kmap);
        CHECK(kmap && sv_kmap_build(set.coords, n, kmap) == 0, "kmap n=%zu: %s", n, sv_last_error());
        size_t bad = kmap_mismatches(&set, kmap);
        CHECK(bad == 0, "kernel map n=%zu: %zu wrong entries", n, bad);
        printf("  n=%-6zu kernel map: %5.2f neighbours per voxel%s\n", n,
               (double)sv_kmap_pairs(kmap, n) / (double)n, bad ? "  WRONG" : "");
        maps mp = {n, 0, kmap, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL};
        int32_t *dcoords = NULL, *ucoords = malloc(8 * n * 3 * sizeof *ucoords);
        mp.up = malloc(8 * n * 2 * sizeof *mp.up);
        CHECK(sv_down_map(set.coords, n, &dcoords, &mp.nd, &mp.down) == 0, "down map n=%zu: %s", n,
              sv_last_error());
        CHECK(ucoords && mp.up && sv_up_map(set.coords, n, ucoords, mp.up) == 0, "up map n=%zu: %s", n,
              sv_last_error());
        if (!mp.down || !ucoords || !mp.up) exit(1);
        size_t dbad = down_mismatches(&set, dcoords, mp.nd, mp.down);
        size_t ubad = up_mismatches(&set, ucoords, mp.up);
        CHECK(dbad == 0 && ubad == 0, "n=%zu: down map %zu, up map %zu wrong entries", n, dbad, ubad);
        printf("  n=%-6zu down map: %zu outputs (%.2f children each)%s; up map: %zu outputs%s\n", n, mp.nd,
               (double)n / (double)mp.nd, dbad ? " WRONG" : "", 8 * n, ubad ? " WRONG" : "");
        mp.dkmap = upload(kmap, n * 27 * sizeof *kmap);
        mp.ddown = upload(mp.down, mp.nd * 8 * sizeof *mp.down);
        mp.dup = upload(mp.up, 8 * n * 2 * sizeof *mp.up);
        for (size_t c = 0; c < NCASES; c++) {
            double e = run_case(&cases[c], &mp);
            CHECK(e <= TOL, "%s n=%zu: error %.3g over %.0e", cases[c].name, n, e, TOL);
            if (!(e <= cases[c].worst)) cases[c].worst = e;
        }
        bwd_maps(&mp);
        for (size_t c = 0; c < NBCASES; c++) {
            double e = run_bwd_case(&bcases[c], &mp);
            CHECK(e <= bcases[c].tol, "%s n=%zu: error %.3g over %.0e", bcases[c].name, n, e, bcases[c].tol);
            if (!(e <= bcases[c].worst)) bcases[c].worst = e;
        }
        clReleaseMemObject(mp.dinv), clReleaseMemObject(mp.dchildren);
        free(mp.inv), free(mp.children);
        clReleaseMemObject(mp.dkmap), clReleaseMemObject(mp.ddown), clReleaseMemObject(mp.dup);
        free(kmap), free(mp.down), free(mp.up), free(dcoords), free(ucoords);
        sv_sparse_free(&set);
    }
    for (size_t c = 0; c < NCASES; c++)
        printf("  %-16s max rel error %.2e  %s\n", cases[c].name, cases[c].worst,
               cases[c].worst <= TOL ? "ok" : "FAILED");
    for (size_t c = 0; c < NBCASES; c++)
        printf("  %-20s max rel error %.2e (bound %.0e)  %s\n", bcases[c].name, bcases[c].worst,
               bcases[c].tol, bcases[c].worst <= bcases[c].tol ? "ok" : "FAILED");
}
