/* test_grad: the backward references (src/nn/nn_ref_bwd.c) against central finite differences
 * in double precision. Every layer, and the Res unit and an MLP head end to end, has a
 * double-precision twin of its forward here. The twin is first checked against the float
 * reference forward (src/nn/nn_ref.c) on the same values, so that differentiating it
 * differentiates the real layer. Then L = sum_i out[i] * r[i] (r random, so dL/dout = r)
 * is differentiated numerically in every element of every input, weight and bias, and
 * compared with the float analytic gradient of the references.
 *
 * The voxel set is a random half of a 6x6x6 block around the origin (negative
 * coordinates too): voxels with and without each of their 27 neighbours, 2x2x2 cells with
 * 1 to 8 children. Channels 3 to 5, never equal in and out, so a transposed weight shows.
 *
 * Error of a gradient tensor: max |analytic - fd| / max |fd|. The analytic side is float
 * (rounding about 1e-7 of the magnitude); the difference is exact for layers linear in
 * the perturbed value and O(H^2) otherwise, so TOL_GRAD = 1e-5 leaves room for float
 * only, and any wrong or missing term (whole gradient terms, size 1e-2 and up) fails. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "error.h"
#include "nn_grad_maps.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"
#include "sparse.h"
#include "twin.h"

#define TOL_FWD 1e-5  /* float forward against its double twin, relative to max |out| */
#define TOL_GRAD 1e-5 /* float analytic gradient against the central difference */
#define H 1e-6        /* the central difference's step */

/* ---- random numbers (splitmix64) ---- */

static uint64_t rng_state = 0x6ead;
static uint64_t rnd64(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}

/* Uniform in [lo, hi), rounded to float so the float and double sides see one value. */
static double frand(double lo, double hi)
{
    return (double)(float)(lo + (hi - lo) * (double)(rnd64() >> 11) * 0x1p-53);
}

/* ---- the voxel set and all its maps ---- */

typedef struct set {
    size_t n, nd, nkeep;
    int32_t *coords, *kmap;  /* [n][3], [n][27] */
    int32_t *down, *inv;     /* Down: [nd][8], its inverse [n][2] */
    int32_t *up, *children;  /* Up of the set: [8n][2], children [n][8] */
    int32_t *keep, *pchild;  /* Up then pruned: kept outputs [nkeep], children [n][8] */
} set;

static void make_set(set *s, int side, double density)
{
    memset(s, 0, sizeof *s);
    s->coords = test_xmalloc((size_t)side * side * side * 3 * sizeof *s->coords);
    int lo = -side / 2;
    for (int x = lo; x < lo + side; x++) /* x, y, z order: canonical */
        for (int y = lo; y < lo + side; y++)
            for (int z = lo; z < lo + side; z++)
                if (frand(0.0, 1.0) < density || (s->n == 0 && z == lo + side - 1)) {
                    int32_t *c = s->coords + 3 * s->n++;
                    c[0] = x, c[1] = y, c[2] = z;
                }
    size_t n = s->n;
    int32_t *dcoords = NULL, *ucoords = test_xmalloc(8 * n * 3 * sizeof *ucoords);
    s->kmap = test_xmalloc(n * 27 * sizeof *s->kmap);
    s->inv = test_xmalloc(n * 2 * sizeof *s->inv);
    s->up = test_xmalloc(8 * n * 2 * sizeof *s->up);
    s->children = test_xmalloc(n * 8 * sizeof *s->children);
    s->keep = test_xmalloc(8 * n * sizeof *s->keep);
    s->pchild = test_xmalloc(n * 8 * sizeof *s->pchild);
    int rc = sv_kmap_build(s->coords, n, s->kmap) || sv_down_map(s->coords, n, &dcoords, &s->nd, &s->down) ||
             sv_down_inverse(s->down, s->nd, n, s->inv) || sv_up_map(s->coords, n, ucoords, s->up) ||
             sv_up_children(s->up, 8 * n, n, s->children);
    CHECK(rc == 0, "maps: %s", sv_last_error());
    if (rc) exit(1);
    /* keep about 3 in 4 of the Up's outputs, as the occupancy pruning would */
    int32_t *pmap = test_xmalloc(8 * n * 2 * sizeof *pmap);
    for (size_t o = 0; o < 8 * n; o++)
        if (rnd64() % 4) {
            s->keep[s->nkeep] = (int32_t)o;
            pmap[2 * s->nkeep] = s->up[2 * o], pmap[2 * s->nkeep + 1] = s->up[2 * o + 1];
            s->nkeep++;
        }
    rc = sv_up_children(pmap, s->nkeep, n, s->pchild);
    CHECK(rc == 0, "pruned up children: %s", sv_last_error());
    size_t holes = 0;
    for (size_t i = 0; i < n * 8; i++) holes += s->pchild[i] < 0;
    CHECK(holes == 8 * n - s->nkeep, "pruned up children: %zu holes for %zu pruned", holes, 8 * n - s->nkeep);
    free(pmap), free(dcoords), free(ucoords);
}

static void free_set(set *s)
{
    free(s->coords), free(s->kmap), free(s->down), free(s->inv), free(s->up), free(s->children);
    free(s->keep), free(s->pchild);
}

/* ---- a problem: its tensors, the double forward, the float forward and gradient ---- */

#define MAXT 7
typedef struct problem problem;
struct problem {
    const char *name;
    const set *s;
    int cin, cout, nt;
    const char *tname[MAXT];
    size_t tsize[MAXT];
    double *t[MAXT]; /* the values (floats held in doubles); the difference perturbs them */
    size_t nout;
    void (*fwd)(const problem *p, double *out);
    void (*ffwd)(const problem *p, float *const *t, float *out);
    void (*grad)(const problem *p, float *const *t, const float *r, float *const *g);
};

static double *dalloc(size_t count) { return test_xmalloc(count * sizeof(double)); }
static float *falloc(size_t count) { return test_xmalloc(count * sizeof(float)); }

/* Adds a tensor of count values uniform in [-scale, scale], kept away from 0 by gap. */
static void add_tensor(problem *p, const char *name, size_t count, double scale, double gap)
{
    int k = p->nt++;
    p->tname[k] = name;
    p->tsize[k] = count;
    p->t[k] = dalloc(count);
    for (size_t i = 0; i < count; i++) {
        double v = frand(-scale, scale);
        if (fabs(v) < gap) v = v < 0 ? -gap : gap;
        p->t[k][i] = v;
    }
}

/* SConv3, Lin, Down, Up, Up then pruned: tensors x, w, b. */
enum { L_SCONV, L_LIN, L_DOWN, L_UP, L_UP_PRUNED };
static int layer_of(const problem *p)
{
    return strstr(p->name, "sconv3") ? L_SCONV : strstr(p->name, "lin") ? L_LIN
           : strstr(p->name, "down") ? L_DOWN : strstr(p->name, "pruned") ? L_UP_PRUNED : L_UP;
}

static void layer_fwd(const problem *p, double *out)
{
    const set *s = p->s;
    switch (layer_of(p)) {
    case L_SCONV: d_sconv3(s->kmap, s->n, p->t[0], p->cin, p->t[1], p->t[2], p->cout, out); break;
    case L_LIN: d_lin(s->n, p->t[0], p->cin, p->t[1], p->t[2], p->cout, out); break;
    case L_DOWN: d_down(s->down, s->nd, p->t[0], p->cin, p->t[1], p->t[2], p->cout, out); break;
    case L_UP: d_up(s->up, 8 * s->n, p->t[0], p->cin, p->t[1], p->t[2], p->cout, out); break;
    default: {
        double *full = dalloc(8 * s->n * (size_t)p->cout);
        d_up(s->up, 8 * s->n, p->t[0], p->cin, p->t[1], p->t[2], p->cout, full);
        for (size_t q = 0; q < s->nkeep; q++)
            memcpy(out + q * p->cout, full + (size_t)s->keep[q] * p->cout, (size_t)p->cout * sizeof *out);
        free(full);
    }
    }
}

static void layer_ffwd(const problem *p, float *const *t, float *out)
{
    const set *s = p->s;
    switch (layer_of(p)) {
    case L_SCONV: sv_ref_sconv3(s->kmap, s->n, t[0], p->cin, t[1], t[2], p->cout, out); break;
    case L_LIN: sv_ref_lin(s->n, t[0], p->cin, t[1], t[2], p->cout, out); break;
    case L_DOWN: sv_ref_down(s->down, s->nd, t[0], p->cin, t[1], t[2], p->cout, out); break;
    case L_UP: sv_ref_up(s->up, 8 * s->n, t[0], p->cin, t[1], t[2], p->cout, out); break;
    default: {
        float *full = falloc(8 * s->n * (size_t)p->cout);
        sv_ref_up(s->up, 8 * s->n, t[0], p->cin, t[1], t[2], p->cout, full);
        for (size_t q = 0; q < s->nkeep; q++)
            memcpy(out + q * p->cout, full + (size_t)s->keep[q] * p->cout, (size_t)p->cout * sizeof *out);
        free(full);
    }
    }
}

static void layer_grad(const problem *p, float *const *t, const float *r, float *const *g)
{
    const set *s = p->s;
    int ci = p->cin, co = p->cout;
    switch (layer_of(p)) {
    case L_SCONV:
        sv_ref_sconv3_bwd_data(s->kmap, s->n, r, ci, t[1], co, g[0]);
        sv_ref_sconv3_bwd_weight(s->kmap, s->n, t[0], ci, r, co, g[1]);
        sv_ref_bias_bwd(s->n, r, co, g[2]);
        break;
    case L_LIN:
        sv_ref_lin_bwd_data(s->n, r, ci, t[1], co, g[0]);
        sv_ref_lin_bwd_weight(s->n, t[0], ci, r, co, g[1]);
        sv_ref_bias_bwd(s->n, r, co, g[2]);
        break;
    case L_DOWN:
        sv_ref_down_bwd_data(s->inv, s->n, r, ci, t[1], co, g[0]);
        sv_ref_down_bwd_weight(s->down, s->nd, t[0], ci, r, co, g[1]);
        sv_ref_bias_bwd(s->nd, r, co, g[2]);
        break;
    case L_UP:
        sv_ref_up_bwd_data(s->children, s->n, r, ci, t[1], co, g[0]);
        sv_ref_up_bwd_weight(s->children, s->n, t[0], ci, r, co, g[1]);
        sv_ref_bias_bwd(8 * s->n, r, co, g[2]);
        break;
    default: /* the pruned outputs are simply absent: children -1 */
        sv_ref_up_bwd_data(s->pchild, s->n, r, ci, t[1], co, g[0]);
        sv_ref_up_bwd_weight(s->pchild, s->n, t[0], ci, r, co, g[1]);
        sv_ref_bias_bwd(s->nkeep, r, co, g[2]);
        break;
    }
}

static void layer_problem(problem *p, const char *name, const set *s, int cin, int cout)
{
    memset(p, 0, sizeof *p);
    p->name = name, p->s = s, p->cin = cin, p->cout = cout;
    int l = layer_of(p);
    size_t taps = l == L_SCONV ? 27 : l == L_LIN ? 1 : 8;
    size_t rows = l == L_DOWN ? s->nd : l == L_UP ? 8 * s->n : l == L_UP_PRUNED ? s->nkeep : s->n;
    p->nout = rows * (size_t)cout;
    add_tensor(p, "d_in", s->n * (size_t)cin, 1.0, 0.0);
    add_tensor(p, "d_w", taps * (size_t)cin * (size_t)cout, 1.0 / sqrt((double)(taps * (size_t)cin)), 0.0);
    add_tensor(p, "d_b", (size_t)cout, 0.1, 0.0);
    p->fwd = layer_fwd, p->ffwd = layer_ffwd, p->grad = layer_grad;
}

/* ReLU on x kept 0.05 away from its kink; the backward from the forward's input and from
 * its output must agree exactly. */
static void relu_fwd(const problem *p, double *out) { d_relu(p->nout, p->t[0], out); }
static void relu_ffwd(const problem *p, float *const *t, float *out) { sv_ref_relu(p->nout, t[0], out); }
static void relu_grad(const problem *p, float *const *t, const float *r, float *const *g)
{
    float *y = falloc(p->nout), *g2 = falloc(p->nout);
    sv_ref_relu_bwd(p->nout, t[0], r, g[0]);
    sv_ref_relu(p->nout, t[0], y);
    sv_ref_relu_bwd(p->nout, y, r, g2);
    CHECK(!memcmp(g[0], g2, p->nout * sizeof *g2), "relu backward: from the output differs from the input");
    free(y), free(g2);
}

/* Add (the residual's join): no backward function, both inputs get dout. */
static void add_fwd(const problem *p, double *out)
{
    for (size_t i = 0; i < p->nout; i++) out[i] = p->t[0][i] + p->t[1][i];
}
static void add_ffwd(const problem *p, float *const *t, float *out) { sv_ref_add(p->nout, t[0], t[1], out); }
static void add_grad(const problem *p, float *const *t, const float *r, float *const *g)
{
    (void)t;
    memcpy(g[0], r, p->nout * sizeof *r);
    memcpy(g[1], r, p->nout * sizeof *r);
}

/* Res = x + SConv3(ReLU(SConv3(x))), c -> c: tensors x, w1, b1, w2, b2. */
static void res_fwd(const problem *p, double *out)
{
    const set *s = p->s;
    int c = p->cin;
    double *a = dalloc(p->nout), *z = dalloc(p->nout);
    d_sconv3(s->kmap, s->n, p->t[0], c, p->t[1], p->t[2], c, a);
    d_relu(p->nout, a, a);
    d_sconv3(s->kmap, s->n, a, c, p->t[3], p->t[4], c, z);
    for (size_t i = 0; i < p->nout; i++) out[i] = p->t[0][i] + z[i];
    free(a), free(z);
}
static void res_ffwd(const problem *p, float *const *t, float *out)
{
    const set *s = p->s;
    int c = p->cin;
    float *a = falloc(p->nout), *z = falloc(p->nout);
    sv_ref_sconv3(s->kmap, s->n, t[0], c, t[1], t[2], c, a);
    sv_ref_relu(p->nout, a, a);
    sv_ref_sconv3(s->kmap, s->n, a, c, t[3], t[4], c, z);
    sv_ref_add(p->nout, t[0], z, out);
    free(a), free(z);
}
static void res_grad(const problem *p, float *const *t, const float *r, float *const *g)
{
    const set *s = p->s;
    int c = p->cin;
    float *a = falloc(p->nout), *h = falloc(p->nout), *dh = falloc(p->nout), *dx = falloc(p->nout);
    sv_ref_sconv3(s->kmap, s->n, t[0], c, t[1], t[2], c, a);
    sv_ref_relu(p->nout, a, h);
    /* second conv: dout = r */
    sv_ref_sconv3_bwd_data(s->kmap, s->n, r, c, t[3], c, dh);
    sv_ref_sconv3_bwd_weight(s->kmap, s->n, h, c, r, c, g[3]);
    sv_ref_bias_bwd(s->n, r, c, g[4]);
    sv_ref_relu_bwd(p->nout, a, dh, dh);
    /* first conv, then the skip path's r */
    sv_ref_sconv3_bwd_data(s->kmap, s->n, dh, c, t[1], c, dx);
    sv_ref_sconv3_bwd_weight(s->kmap, s->n, t[0], c, dh, c, g[1]);
    sv_ref_bias_bwd(s->n, dh, c, g[2]);
    sv_ref_add(p->nout, r, dx, g[0]);
    free(a), free(h), free(dh), free(dx);
}

/* The head MLP(a, b, 1) = Lin(a->b), ReLU, Lin(b->b), ReLU, Lin(b->1): tensors x, w1, b1,
 * w2, b2, w3, b3. */
static void mlp_fwd(const problem *p, double *out)
{
    size_t n = p->s->n;
    int a = p->cin, b = p->cout;
    double *h1 = dalloc(n * b), *h2 = dalloc(n * b);
    d_lin(n, p->t[0], a, p->t[1], p->t[2], b, h1);
    d_relu(n * b, h1, h1);
    d_lin(n, h1, b, p->t[3], p->t[4], b, h2);
    d_relu(n * b, h2, h2);
    d_lin(n, h2, b, p->t[5], p->t[6], 1, out);
    free(h1), free(h2);
}
static void mlp_ffwd(const problem *p, float *const *t, float *out)
{
    size_t n = p->s->n;
    int a = p->cin, b = p->cout;
    float *h1 = falloc(n * b), *h2 = falloc(n * b);
    sv_ref_lin(n, t[0], a, t[1], t[2], b, h1);
    sv_ref_relu(n * b, h1, h1);
    sv_ref_lin(n, h1, b, t[3], t[4], b, h2);
    sv_ref_relu(n * b, h2, h2);
    sv_ref_lin(n, h2, b, t[5], t[6], 1, out);
    free(h1), free(h2);
}
static void mlp_grad(const problem *p, float *const *t, const float *r, float *const *g)
{
    size_t n = p->s->n;
    int a = p->cin, b = p->cout;
    float *h1 = falloc(n * b), *h2 = falloc(n * b), *d1 = falloc(n * b), *d2 = falloc(n * b);
    sv_ref_lin(n, t[0], a, t[1], t[2], b, h1);
    sv_ref_relu(n * b, h1, h1); /* in place: the backward works from the output */
    sv_ref_lin(n, h1, b, t[3], t[4], b, h2);
    sv_ref_relu(n * b, h2, h2);
    sv_ref_lin_bwd_weight(n, h2, b, r, 1, g[5]);
    sv_ref_bias_bwd(n, r, 1, g[6]);
    sv_ref_lin_bwd_data(n, r, b, t[5], 1, d2);
    sv_ref_relu_bwd(n * b, h2, d2, d2);
    sv_ref_lin_bwd_weight(n, h1, b, d2, b, g[3]);
    sv_ref_bias_bwd(n, d2, b, g[4]);
    sv_ref_lin_bwd_data(n, d2, b, t[3], b, d1);
    sv_ref_relu_bwd(n * b, h1, d1, d1);
    sv_ref_lin_bwd_weight(n, t[0], a, d1, b, g[1]);
    sv_ref_bias_bwd(n, d1, b, g[2]);
    sv_ref_lin_bwd_data(n, d1, a, t[1], b, g[0]);
    free(h1), free(h2), free(d1), free(d2);
}

/* ---- the check ---- */

static double loss(const problem *p, const double *r, double *out)
{
    p->fwd(p, out);
    double l = 0.0;
    for (size_t i = 0; i < p->nout; i++) l += out[i] * r[i];
    return l;
}

static double worst_fwd, worst_grad;

static void run_problem(problem *p)
{
    float *ft[MAXT], *g[MAXT];
    for (int k = 0; k < p->nt; k++) {
        ft[k] = falloc(p->tsize[k]), g[k] = falloc(p->tsize[k]);
        for (size_t i = 0; i < p->tsize[k]; i++) ft[k][i] = (float)p->t[k][i];
    }
    /* the twin against the reference forward */
    double *out = dalloc(p->nout), *r = dalloc(p->nout);
    float *fout = falloc(p->nout), *fr = falloc(p->nout);
    p->fwd(p, out);
    p->ffwd(p, ft, fout);
    double dmax = 0.0, emax = 0.0;
    for (size_t i = 0; i < p->nout; i++) {
        dmax = fmax(dmax, fabs(out[i]));
        double e = fabs((double)fout[i] - out[i]);
        if (!(e <= emax)) emax = e;
    }
    double efwd = emax / fmax(dmax, 1e-300);
    CHECK(efwd <= TOL_FWD, "%s: float forward against the double twin: %.3g", p->name, efwd);
    if (!(efwd <= worst_fwd)) worst_fwd = efwd;
    for (size_t i = 0; i < p->nout; i++) r[i] = fr[i] = (float)frand(-1.0, 1.0);
    p->grad(p, ft, fr, g);
    printf("  %-22s fwd %.1e  ", p->name, efwd);
    for (int k = 0; k < p->nt; k++) {
        double fdmax = 0.0, err = 0.0;
        for (size_t i = 0; i < p->tsize[k]; i++) {
            double v = p->t[k][i];
            p->t[k][i] = v + H;
            double lp = loss(p, r, out);
            p->t[k][i] = v - H;
            double lm = loss(p, r, out);
            p->t[k][i] = v;
            double fd = (lp - lm) / (2.0 * H);
            fdmax = fmax(fdmax, fabs(fd));
            double e = fabs((double)g[k][i] - fd);
            if (!(e <= err)) err = e;
        }
        err /= fmax(fdmax, 1e-300);
        CHECK(err <= TOL_GRAD, "%s %s: analytic against central difference: %.3g", p->name, p->tname[k], err);
        if (!(err <= worst_grad)) worst_grad = err;
        printf(" %s %.1e", p->tname[k], err);
    }
    printf("\n");
    for (int k = 0; k < p->nt; k++) free(ft[k]), free(g[k]), free(p->t[k]);
    free(out), free(r), free(fout), free(fr);
}

int main(void)
{
    set s;
    make_set(&s, 6, 0.5);
    printf("set: %zu voxels, %.2f neighbours each; down: %zu cells; up: %zu outputs, %zu kept\n", s.n,
           (double)sv_kmap_pairs(s.kmap, s.n) / (double)s.n, s.nd, 8 * s.n, s.nkeep);
    problem p;
    static const int shapes[][2] = {{3, 5}, {5, 3}};
    static const char *const names[][2] = {
        {"sconv3 3->5", "sconv3 5->3"}, {"lin 3->5", "lin 5->3"}, {"down 3->5", "down 5->3"},
        {"up 3->5", "up 5->3"}, {"up 3->5 pruned", "up 5->3 pruned"}};
    for (int l = 0; l < 5; l++)
        for (int sh = 0; sh < 2; sh++) {
            layer_problem(&p, names[l][sh], &s, shapes[sh][0], shapes[sh][1]);
            run_problem(&p);
        }

    memset(&p, 0, sizeof p);
    p.name = "relu", p.s = &s, p.cin = p.cout = 4, p.nout = s.n * 4;
    add_tensor(&p, "d_in", p.nout, 1.0, 0.05);
    p.fwd = relu_fwd, p.ffwd = relu_ffwd, p.grad = relu_grad;
    run_problem(&p);

    memset(&p, 0, sizeof p);
    p.name = "add", p.s = &s, p.cin = p.cout = 4, p.nout = s.n * 4;
    add_tensor(&p, "d_a", p.nout, 1.0, 0.0);
    add_tensor(&p, "d_b", p.nout, 1.0, 0.0);
    p.fwd = add_fwd, p.ffwd = add_ffwd, p.grad = add_grad;
    run_problem(&p);

    memset(&p, 0, sizeof p);
    p.name = "res 4 (end to end)", p.s = &s, p.cin = p.cout = 4, p.nout = s.n * 4;
    add_tensor(&p, "d_x", p.nout, 1.0, 0.0);
    add_tensor(&p, "d_w1", 27 * 16, 1.0 / sqrt(27.0 * 4), 0.0);
    add_tensor(&p, "d_b1", 4, 0.1, 0.0);
    add_tensor(&p, "d_w2", 27 * 16, 1.0 / sqrt(27.0 * 4), 0.0);
    add_tensor(&p, "d_b2", 4, 0.1, 0.0);
    p.fwd = res_fwd, p.ffwd = res_ffwd, p.grad = res_grad;
    run_problem(&p);

    memset(&p, 0, sizeof p);
    p.name = "mlp 3,5,1 (end to end)", p.s = &s, p.cin = 3, p.cout = 5, p.nout = s.n;
    add_tensor(&p, "d_x", s.n * 3, 1.0, 0.0);
    add_tensor(&p, "d_w1", 15, 1.0 / sqrt(3.0), 0.0);
    add_tensor(&p, "d_b1", 5, 0.1, 0.0);
    add_tensor(&p, "d_w2", 25, 1.0 / sqrt(5.0), 0.0);
    add_tensor(&p, "d_b2", 5, 0.1, 0.0);
    add_tensor(&p, "d_w3", 5, 1.0 / sqrt(5.0), 0.0);
    add_tensor(&p, "d_b3", 1, 0.1, 0.0);
    p.fwd = mlp_fwd, p.ffwd = mlp_ffwd, p.grad = mlp_grad;
    run_problem(&p);

    printf("worst: forward %.2e (bound %.0e), gradient %.2e (bound %.0e)\n", worst_fwd, TOL_FWD, worst_grad,
           TOL_GRAD);
    free_set(&s);
    return check_result("test_grad");
}
