/* bdrate: Bjontegaard delta rate and table aggregation for benchmarks/rd.sh output.
 *
 *   bdrate bd RD.tsv [--metric COL] [--fit pchip|cubic] [--test PREFIX] [--per-mesh]
 *                    [--floor-frac F] [--floor D]
 *   bdrate summary RD.tsv              medians per (codec, setting), markdown
 *   bdrate curves RD.tsv [--by category|mesh|all]   median curves for plotting, TSV
 *   bdrate --self-test                 synthetic curves (registered with ctest)
 *
 * RD.tsv is the table benchmarks/rd.sh writes: one row per (mesh, codec, setting), columns
 * found by their header names (mesh, category, faces, codec, setting, bytes, enc_s, dec_s
 * and the eval metrics, e.g. surface_chamfer_l1, chamfer_l1). Rows of codec "floor" hold the
 * paper protocol's sampling floor of a mesh (the mesh evaluated against itself).
 *
 * Method. A curve is the points (distortion D, rate R = bytes) of one codec on one mesh.
 * Points with a missing or non-positive D or R are dropped, then the dominated ones (a
 * point is kept only if its rate is below that of every point with a lower distortion,
 * i.e. the lower-left envelope), so a curve is strictly decreasing in rate. The fit is
 * of y = ln R as a function of x = log10 D (Chamfer distances span decades, so the log
 * axis plays the role PSNR plays in the classic method):
 *   pchip  (default) monotone piecewise cubic Hermite interpolation through the points
 *          (Fritsch-Carlson slopes), the piecewise-cubic variant of VCEG-AI11 that
 *          works with any number of points >= 2 and never overshoots;
 *   cubic  the classic Bjontegaard (VCEG-M33) fit: a least-squares cubic polynomial in x
 *          (needs >= 4 points), integrated analytically.
 * Both curves are integrated over the overlap of their distortion ranges [lo, hi];
 * BD-rate = exp(mean over the overlap of (y_test - y_ref)) - 1, in percent: -50% means the
 * test codec needs half the bytes of the reference at equal distortion. No overlap, or
 * fewer points than the fit needs, gives "not computable". For the paper protocol a pair
 * is flagged "near floor" (and left out of the aggregates) when the whole overlap lies
 * within F (default 10%) of that mesh's sampling floor: hi <= (1 + F) * floor.
 */
#define _POSIX_C_SOURCE 200809L
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXCOL 64
#define MAXP 64

typedef struct { double d, r; } pt;

enum { BD_OK = 0, BD_FEW = 1, BD_NOOVERLAP = 2 };
enum { FIT_PCHIP = 0, FIT_CUBIC = 1 };

/* ---- curve fitting ---- */

static int cmp_pt(const void *a, const void *b)
{
    const pt *p = a, *q = b;
    if (p->d != q->d) return p->d < q->d ? -1 : 1;
    if (p->r != q->r) return p->r < q->r ? -1 : 1;
    return 0;
}

/* Drops invalid and dominated points; writes x = log10 D, y = ln R. Returns the count. */
static int prep(const pt *in, int n, double *x, double *y)
{
    pt p[MAXP];
    int m = 0;
    for (int i = 0; i < n && m < MAXP; i++)
        if (isfinite(in[i].d) && isfinite(in[i].r) && in[i].d > 0 && in[i].r > 0) p[m++] = in[i];
    qsort(p, (size_t)m, sizeof *p, cmp_pt);
    int k = 0;
    for (int i = 0; i < m; i++) {
        if (k > 0 && !(p[i].r < exp(y[k - 1]))) continue;
        if (k > 0 && log10(p[i].d) <= x[k - 1]) continue;
        x[k] = log10(p[i].d);
        y[k] = log(p[i].r);
        k++;
    }
    return k;
}

static double sgn(double v) { return (v > 0) - (v < 0); }

static void pchip_slopes(const double *x, const double *y, int n, double *m)
{
    double h[MAXP], del[MAXP];
    for (int k = 0; k < n - 1; k++) {
        h[k] = x[k + 1] - x[k];
        del[k] = (y[k + 1] - y[k]) / h[k];
    }
    if (n == 2) {
        m[0] = m[1] = del[0];
        return;
    }
    for (int k = 1; k < n - 1; k++) {
        if (del[k - 1] * del[k] <= 0) {
            m[k] = 0;
        } else {
            double w1 = 2 * h[k] + h[k - 1], w2 = h[k] + 2 * h[k - 1];
            m[k] = (w1 + w2) / (w1 / del[k - 1] + w2 / del[k]);
        }
    }
    /* one-sided three-point ends, kept shape-preserving */
    double m0 = ((2 * h[0] + h[1]) * del[0] - h[0] * del[1]) / (h[0] + h[1]);
    if (sgn(m0) != sgn(del[0])) m0 = 0;
    else if (sgn(del[0]) != sgn(del[1]) && fabs(m0) > fabs(3 * del[0])) m0 = 3 * del[0];
    m[0] = m0;
    int e = n - 2;
    double me = ((2 * h[e] + h[e - 1]) * del[e] - h[e] * del[e - 1]) / (h[e] + h[e - 1]);
    if (sgn(me) != sgn(del[e])) me = 0;
    else if (sgn(del[e]) != sgn(del[e - 1]) && fabs(me) > fabs(3 * del[e])) me = 3 * del[e];
    m[n - 1] = me;
}

static double pchip_eval(const double *x, const double *y, const double *m, int n, double t)
{
    int k = 0;
    while (k < n - 2 && t > x[k + 1]) k++;
    double h = x[k + 1] - x[k], s = (t - x[k]) / h;
    double h00 = (1 + 2 * s) * (1 - s) * (1 - s), h10 = s * (1 - s) * (1 - s);
    double h01 = s * s * (3 - 2 * s), h11 = s * s * (s - 1);
    return h00 * y[k] + h10 * h * m[k] + h01 * y[k + 1] + h11 * h * m[k + 1];
}

/* mean of the pchip interpolant over [lo, hi], composite Simpson (the interpolant is a
 * cubic per segment; 2000 intervals put the error far below any printed digit) */
static double pchip_mean(const double *x, const double *y, int n, double lo, double hi)
{
    double m[MAXP];
    pchip_slopes(x, y, n, m);
    int N = 2000;
    double h = (hi - lo) / N, s = 0;
    for (int i = 0; i <= N; i++) {
        double w = (i == 0 || i == N) ? 1 : (i % 2 ? 4 : 2);
        s += w * pchip_eval(x, y, m, n, lo + i * h);
    }
    return s * h / 3 / (hi - lo);
}

/* least-squares cubic of y in u = (x - c) / w, then its mean over [lo, hi] analytically */
static int cubic_mean(const double *x, const double *y, int n, double lo, double hi, double *out)
{
    double c = 0, w = 0;
    for (int i = 0; i < n; i++) c += x[i];
    c /= n;
    for (int i = 0; i < n; i++) w = fmax(w, fabs(x[i] - c));
    if (!(w > 0)) return -1;
    double A[4][5] = {{0}};
    for (int i = 0; i < n; i++) {
        double u = (x[i] - c) / w, p[7];
        p[0] = 1;
        for (int j = 1; j < 7; j++) p[j] = p[j - 1] * u;
        for (int r = 0; r < 4; r++) {
            for (int s = 0; s < 4; s++) A[r][s] += p[r + s];
            A[r][4] += y[i] * p[r];
        }
    }
    for (int col = 0; col < 4; col++) {
        int piv = col;
        for (int r = col + 1; r < 4; r++)
            if (fabs(A[r][col]) > fabs(A[piv][col])) piv = r;
        if (fabs(A[piv][col]) < 1e-12) return -1;
        for (int s = 0; s < 5; s++) {
            double t = A[col][s];
            A[col][s] = A[piv][s];
            A[piv][s] = t;
        }
        for (int r = 0; r < 4; r++) {
            if (r == col) continue;
            double f = A[r][col] / A[col][col];
            for (int s = col; s < 5; s++) A[r][s] -= f * A[col][s];
        }
    }
    double a = (lo - c) / w, b = (hi - c) / w, integral = 0;
    for (int j = 0; j < 4; j++) {
        double coef = A[j][4] / A[j][j];
        integral += coef * (pow(b, j + 1) - pow(a, j + 1)) / (j + 1);
    }
    *out = integral / (b - a);
    return 0;
}

/* BD-rate (percent) of curve t against curve r. Returns BD_OK, BD_FEW or BD_NOOVERLAP;
 * lo/hi (if non-NULL) get the overlap in distortion units. */
static int bd_rate(const pt *t, int nt, const pt *r, int nr, int fit, double *pct, double *lo, double *hi)
{
    double xt[MAXP], yt[MAXP], xr[MAXP], yr[MAXP];
    int need = fit == FIT_CUBIC ? 4 : 2;
    nt = prep(t, nt, xt, yt);
    nr = prep(r, nr, xr, yr);
    if (nt < need || nr < need) return BD_FEW;
    double a = fmax(xt[0], xr[0]), b = fmin(xt[nt - 1], xr[nr - 1]);
    if (!(b > a)) return BD_NOOVERLAP;
    double mt, mr;
    if (fit == FIT_CUBIC) {
        if (cubic_mean(xt, yt, nt, a, b, &mt) || cubic_mean(xr, yr, nr, a, b, &mr)) return BD_FEW;
    } else {
        mt = pchip_mean(xt, yt, nt, a, b);
        mr = pchip_mean(xr, yr, nr, a, b);
    }
    *pct = (exp(mt - mr) - 1) * 100;
    if (lo) *lo = pow(10, a);
    if (hi) *hi = pow(10, b);
    return BD_OK;
}

/* ---- statistics ---- */

static int cmp_dbl(const void *a, const void *b)
{
    double p = *(const double *)a, q = *(const double *)b;
    return (p > q) - (p < q);
}

static double median(double *v, int n)
{
    if (n == 0) return NAN;
    qsort(v, (size_t)n, sizeof *v, cmp_dbl);
    return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

static double mean(const double *v, int n)
{
    if (n == 0) return NAN;
    double s = 0;
    for (int i = 0; i < n; i++) s += v[i];
    return s / n;
}

/* ---- self-test ---- */

static int fails;
static void check(int ok, const char *what)
{
    printf("%s: %s\n", ok ? "ok  " : "FAIL", what);
    if (!ok) fails++;
}

static int self_test(void)
{
    pt a[9], b[9], c[9], d[4], e[9];
    for (int i = 0; i < 9; i++) {
        double D = 1e-4 * pow(2, i);              /* 1e-4 .. 2.56e-2 */
        a[i].d = b[i].d = c[i].d = D;
        a[i].r = 3e3 * pow(D / 1e-4, -1.7) + 150; /* curved on log-log axes */
        b[i].r = 2 * a[i].r;
        c[i].r = a[i].r;
        e[i].d = D * 1.37;                        /* same curve, other sample positions */
        e[i].r = 2 * (3e3 * pow(e[i].d / 1e-4, -1.7) + 150);
    }
    for (int i = 0; i < 4; i++) {
        d[i].d = 1.0 + i;                          /* far above every other curve */
        d[i].r = 100.0 / (i + 1);
    }
    for (int fit = 0; fit < 2; fit++) {
        const char *fn = fit ? "cubic" : "pchip";
        char msg[160];
        double p = NAN, lo, hi;
        int st = bd_rate(a, 9, b, 9, fit, &p, &lo, &hi);
        snprintf(msg, sizeof msg, "%s: half the rate -> -50%% (got %.4f%%)", fn, p);
        check(st == BD_OK && fabs(p + 50) < 0.1, msg);
        st = bd_rate(b, 9, a, 9, fit, &p, &lo, &hi);
        snprintf(msg, sizeof msg, "%s: twice the rate -> +100%% (got %.4f%%)", fn, p);
        check(st == BD_OK && fabs(p - 100) < 0.2, msg);
        st = bd_rate(a, 9, c, 9, fit, &p, &lo, &hi);
        snprintf(msg, sizeof msg, "%s: identical curves -> 0%% (got %.6f%%)", fn, p);
        check(st == BD_OK && fabs(p) < 1e-9, msg);
        st = bd_rate(a, 9, e, 9, fit, &p, &lo, &hi);
        snprintf(msg, sizeof msg, "%s: half the rate, other sample positions -> -50%% (got %.3f%%)", fn, p);
        check(st == BD_OK && fabs(p + 50) < (fit ? 1.5 : 1.0), msg);
        st = bd_rate(a, 9, d, 4, fit, &p, &lo, &hi);
        snprintf(msg, sizeof msg, "%s: no overlap -> not computable (status %d)", fn, st);
        check(st == BD_NOOVERLAP, msg);
        st = bd_rate(a, 1, b, 9, fit, &p, &lo, &hi);
        snprintf(msg, sizeof msg, "%s: one point -> not computable (status %d)", fn, st);
        check(st == BD_FEW, msg);
        st = bd_rate(a, 0, b, 0, fit, &p, &lo, &hi);
        check(st == BD_FEW, "empty curves -> not computable");
    }
    /* dominated and invalid points are dropped: adding them changes nothing */
    {
        pt a2[12];
        memcpy(a2, a, sizeof a);
        a2[9] = (pt){a[4].d * 1.1, a[4].r * 3};  /* worse on both axes */
        a2[10] = (pt){NAN, 5};
        a2[11] = (pt){0, 7};
        double p1 = NAN, p2 = NAN;
        bd_rate(a, 9, b, 9, FIT_PCHIP, &p1, NULL, NULL);
        int st = bd_rate(a2, 12, b, 9, FIT_PCHIP, &p2, NULL, NULL);
        check(st == BD_OK && fabs(p1 - p2) < 1e-9, "dominated, NaN and zero points are ignored");
    }
    /* partial overlap: the mean is over the overlap only */
    {
        double p = NAN, lo = 0, hi = 0;
        int st = bd_rate(a, 9, b + 3, 6, FIT_PCHIP, &p, &lo, &hi);
        check(st == BD_OK && fabs(p + 50) < 0.1 && fabs(lo - a[3].d) < 1e-12 && fabs(hi - a[8].d) < 1e-12,
              "partial overlap -> -50% over the shared range");
    }
    {
        double v[] = {5, 1, 3, 2};
        check(median(v, 4) == 2.5 && median(v, 3) == 2 && fabs(mean(v, 4) - 2.75) < 1e-12, "median and mean");
    }
    printf("%s\n", fails ? "bdrate self-test FAILED" : "bdrate self-test passed");
    return fails ? 1 : 0;
}

/* ---- the TSV ---- */

typedef struct {
    char *f[MAXCOL];
    int nf;
} row;

static char *hdr[MAXCOL];
static int nhdr;
static row *rows;
static int nrows;

static void die(const char *m, const char *a)
{
    fprintf(stderr, "bdrate: %s%s\n", m, a ? a : "");
    exit(1);
}

static int split(char *line, char **f)
{
    int n = 0;
    line[strcspn(line, "\r\n")] = 0;
    char *p = line;
    while (n < MAXCOL) {
        f[n++] = p;
        char *t = strchr(p, '\t');
        if (!t) break;
        *t = 0;
        p = t + 1;
    }
    return n;
}

static void load(const char *path)
{
    FILE *fp = fopen(path, "r");
    if (!fp) die("cannot open ", path);
    char buf[8192];
    if (!fgets(buf, sizeof buf, fp)) die("empty table ", path);
    char *h = strdup(buf);
    nhdr = split(h, hdr);
    int cap = 0;
    while (fgets(buf, sizeof buf, fp)) {
        if (buf[0] == '\n' || buf[0] == '#') continue;
        if (!strncmp(buf, "mesh\t", 5)) continue; /* header of a concatenated part */
        if (nrows == cap) {
            cap = cap ? cap * 2 : 256;
            rows = realloc(rows, (size_t)cap * sizeof *rows);
            if (!rows) die("out of memory", NULL);
        }
        char *l = strdup(buf);
        rows[nrows].nf = split(l, rows[nrows].f);
        nrows++;
    }
    fclose(fp);
}

static int col(const char *name, int required)
{
    for (int i = 0; i < nhdr; i++)
        if (!strcmp(hdr[i], name)) return i;
    if (required) die("no column ", name);
    return -1;
}

static const char *str(const row *r, int c) { return c >= 0 && c < r->nf ? r->f[c] : ""; }

static double num(const row *r, int c)
{
    const char *s = str(r, c);
    char *e;
    if (!*s) return NAN;
    double v = strtod(s, &e);
    return e == s ? NAN : v;
}

/* distinct strings */
typedef struct {
    const char *s[4096];
    int n;
} strset;

static int set_add(strset *z, const char *s)
{
    for (int i = 0; i < z->n; i++)
        if (!strcmp(z->s[i], s)) return i;
    if (z->n == 4096) die("too many distinct values", NULL);
    z->s[z->n] = s;
    return z->n++;
}

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static const char *band_of(double faces)
{
    if (!isfinite(faces)) return "?";
    return faces < 5000 ? "< 5k faces" : faces <= 50000 ? "5k-50k faces" : "> 50k faces";
}

static const char *fmt_pct(char *b, size_t n, double v)
{
    if (!isfinite(v)) snprintf(b, n, "-");
    else snprintf(b, n, "%+.1f%%", v);
    return b;
}

/* ---- bd ---- */

typedef struct {
    const char *mesh, *category;
    double faces, floor;
} meshinfo;

static int cmd_bd(int argc, char **argv)
{
    const char *metric = "surface_chamfer_l1", *test = "sirvdb";
    int fit = FIT_PCHIP, per_mesh = 0;
    double floor_frac = 0.10, floor_default = NAN;
    const char *path = NULL;
    for (int i = 0; i < argc; i++) {
        if (!strcmp(argv[i], "--metric") && i + 1 < argc) metric = argv[++i];
        else if (!strcmp(argv[i], "--test") && i + 1 < argc) test = argv[++i];
        else if (!strcmp(argv[i], "--fit") && i + 1 < argc) {
            i++;
            if (!strcmp(argv[i], "pchip")) fit = FIT_PCHIP;
            else if (!strcmp(argv[i], "cubic")) fit = FIT_CUBIC;
            else die("unknown fit ", argv[i]);
        } else if (!strcmp(argv[i], "--per-mesh")) per_mesh = 1;
        else if (!strcmp(argv[i], "--floor-frac") && i + 1 < argc) floor_frac = atof(argv[++i]);
        else if (!strcmp(argv[i], "--floor") && i + 1 < argc) floor_default = atof(argv[++i]);
        else if (argv[i][0] == '-') die("unknown option ", argv[i]);
        else path = argv[i];
    }
    if (!path) die("usage: bdrate bd RD.tsv [--metric COL] [--fit pchip|cubic] [--test PREFIX] [--per-mesh]", NULL);
    load(path);
    int cm = col("mesh", 1), cc = col("codec", 1), cb = col("bytes", 1), cd = col(metric, 1);
    int ccat = col("category", 0), cf = col("faces", 0), cpaper = col("chamfer_l1", 0);
    int paper = !strcmp(metric, "chamfer_l1");

    strset meshes = {0}, codecs = {0};
    for (int i = 0; i < nrows; i++) {
        set_add(&meshes, str(&rows[i], cm));
        if (strcmp(str(&rows[i], cc), "floor")) set_add(&codecs, str(&rows[i], cc));
    }
    qsort(codecs.s, (size_t)codecs.n, sizeof codecs.s[0], cmp_str);
    meshinfo *mi = calloc((size_t)meshes.n, sizeof *mi);
    for (int j = 0; j < meshes.n; j++) {
        mi[j].mesh = meshes.s[j];
        mi[j].category = "?";
        mi[j].faces = NAN;
        mi[j].floor = floor_default;
    }
    for (int i = 0; i < nrows; i++) {
        int j = set_add(&meshes, str(&rows[i], cm));
        if (ccat >= 0 && *str(&rows[i], ccat)) mi[j].category = str(&rows[i], ccat);
        if (cf >= 0 && isfinite(num(&rows[i], cf))) mi[j].faces = num(&rows[i], cf);
        if (!strcmp(str(&rows[i], cc), "floor") && cpaper >= 0 && isfinite(num(&rows[i], cpaper)))
            mi[j].floor = num(&rows[i], cpaper);
    }
    const char *tests[64], *refs[64];
    int nt = 0, nr = 0;
    for (int k = 0; k < codecs.n; k++) {
        if (!strncmp(codecs.s[k], test, strlen(test))) { if (nt < 64) tests[nt++] = codecs.s[k]; }
        else if (nr < 64) refs[nr++] = codecs.s[k];
    }
    if (nt == 0 || nr == 0) {
        printf("(no curve pairs: %d test codecs matching \"%s\", %d peers)\n", nt, test, nr);
        return 0;
    }
    /* per (test, ref, mesh) */
    int npair = nt * nr;
    double *res = malloc(sizeof(double) * (size_t)npair * (size_t)meshes.n);
    int *stat = malloc(sizeof(int) * (size_t)npair * (size_t)meshes.n); /* 0 ok, 1 few, 2 no overlap, 3 floor */
    for (int a = 0; a < nt; a++)
        for (int b = 0; b < nr; b++)
            for (int j = 0; j < meshes.n; j++) {
                pt pa[MAXP], pb[MAXP];
                int na = 0, nb = 0;
                for (int i = 0; i < nrows; i++) {
                    const row *r = &rows[i];
                    if (strcmp(str(r, cm), mi[j].mesh)) continue;
                    const char *c = str(r, cc);
                    if (!strcmp(c, tests[a]) && na < MAXP) pa[na++] = (pt){num(r, cd), num(r, cb)};
                    if (!strcmp(c, refs[b]) && nb < MAXP) pb[nb++] = (pt){num(r, cd), num(r, cb)};
                }
                size_t idx = ((size_t)(a * nr + b)) * (size_t)meshes.n + (size_t)j;
                double p = NAN, lo = NAN, hi = NAN;
                int st = bd_rate(pa, na, pb, nb, fit, &p, &lo, &hi);
                if (st == BD_OK && paper && isfinite(mi[j].floor) && hi <= (1 + floor_frac) * mi[j].floor) st = 3;
                stat[idx] = st;
                res[idx] = p;
            }

    printf("BD-rate (%s fit of ln bytes against log10 %s, mean over the overlap of the two curves; "
           "negative: the first codec needs fewer bytes at equal distortion)\n\n", fit ? "cubic" : "pchip", metric);
    /* groups: all, bands, categories */
    strset cats = {0};
    for (int j = 0; j < meshes.n; j++) set_add(&cats, mi[j].category);
    qsort(cats.s, (size_t)cats.n, sizeof cats.s[0], cmp_str);
    const char *bands[3] = {"< 5k faces", "5k-50k faces", "> 50k faces"};
    int ngroups = 1 + 3 + cats.n;
    for (int a = 0; a < nt; a++) {
        printf("| %s vs | meshes |", tests[a]);
        for (int b = 0; b < nr; b++) printf(" %s: median / mean (n) |", refs[b]);
        printf("\n|---|---|");
        for (int b = 0; b < nr; b++) printf("---|");
        printf("\n");
        for (int g = 0; g < ngroups; g++) {
            char label[160];
            if (g == 0) snprintf(label, sizeof label, "**all**");
            else if (g <= 3) snprintf(label, sizeof label, "band %s", bands[g - 1]);
            else snprintf(label, sizeof label, "%s", cats.s[g - 4]);
            int inmesh = 0;
            for (int j = 0; j < meshes.n; j++) {
                int in = g == 0 || (g <= 3 ? !strcmp(band_of(mi[j].faces), bands[g - 1])
                                           : !strcmp(mi[j].category, cats.s[g - 4]));
                inmesh += in;
            }
            if (inmesh == 0) continue;
            printf("| %s | %d |", label, inmesh);
            for (int b = 0; b < nr; b++) {
                double v[4096];
                int n = 0;
                for (int j = 0; j < meshes.n; j++) {
                    int in = g == 0 || (g <= 3 ? !strcmp(band_of(mi[j].faces), bands[g - 1])
                                               : !strcmp(mi[j].category, cats.s[g - 4]));
                    size_t idx = ((size_t)(a * nr + b)) * (size_t)meshes.n + (size_t)j;
                    if (in && stat[idx] == 0) v[n++] = res[idx];
                }
                char s1[32], s2[32];
                double mu = mean(v, n);
                if (n) printf(" %s / %s (%d) |", fmt_pct(s1, sizeof s1, median(v, n)), fmt_pct(s2, sizeof s2, mu), n);
                else printf(" - (0) |");
            }
            printf("\n");
        }
        printf("\n");
        for (int b = 0; b < nr; b++) {
            int cnt[4] = {0};
            for (int j = 0; j < meshes.n; j++) cnt[stat[((size_t)(a * nr + b)) * (size_t)meshes.n + (size_t)j]]++;
            printf("- %s vs %s: %d meshes computable, %d not (too few points), %d not (no overlap)", tests[a], refs[b],
                   cnt[0], cnt[1], cnt[2]);
            if (paper) printf(", %d near the sampling floor (overlap within %.0f%% of it, not meaningful)", cnt[3],
                              floor_frac * 100);
            printf("\n");
        }
        printf("\n");
        if (per_mesh) {
            printf("| mesh | category | faces |");
            for (int b = 0; b < nr; b++) printf(" vs %s |", refs[b]);
            printf("\n|---|---|---|");
            for (int b = 0; b < nr; b++) printf("---|");
            printf("\n");
            for (int j = 0; j < meshes.n; j++) {
                printf("| %s | %s | %.0f |", mi[j].mesh, mi[j].category, mi[j].faces);
                for (int b = 0; b < nr; b++) {
                    size_t idx = ((size_t)(a * nr + b)) * (size_t)meshes.n + (size_t)j;
                    char s[32];
                    switch (stat[idx]) {
                    case 0: printf(" %s |", fmt_pct(s, sizeof s, res[idx])); break;
                    case 1: printf(" n/c (points) |"); break;
                    case 2: printf(" n/c (no overlap) |"); break;
                    default: printf(" floor (%s) |", fmt_pct(s, sizeof s, res[idx])); break;
                    }
                }
                printf("\n");
            }
            printf("\n");
        }
    }
    return 0;
}

/* ---- summary and curves ---- */

typedef struct {
    const char *group, *codec;
    double setting;
} key;

/* median of column c over the selected rows (NaN when the column is absent or empty) */
static double med_col(const int *sel, int n, double *v, int c)
{
    if (c < 0) return NAN;
    int m = 0;
    for (int i = 0; i < n; i++) {
        double x = num(&rows[sel[i]], c);
        if (isfinite(x)) v[m++] = x;
    }
    return median(v, m);
}

static int cmd_summary(int argc, char **argv, int curves)
{
    const char *path = NULL, *by = "all";
    for (int i = 0; i < argc; i++) {
        if (!strcmp(argv[i], "--by") && i + 1 < argc) by = argv[++i];
        else if (argv[i][0] == '-') die("unknown option ", argv[i]);
        else path = argv[i];
    }
    if (!path) die("usage: bdrate summary|curves RD.tsv [--by category|mesh|all]", NULL);
    load(path);
    int cm = col("mesh", 1), cc = col("codec", 1), cs = col("setting", 1), cb = col("bytes", 1);
    int ccat = col("category", 0), ce = col("enc_s", 0), cdd = col("dec_s", 0);
    const char *mnames[] = {"surface_chamfer_l1", "surface_fscore", "surface_hausdorff", "chamfer_l1", "fscore",
                            "normal_consistency"};
    int mc[6];
    for (int k = 0; k < 6; k++) mc[k] = col(mnames[k], 0);
    int gcol = !strcmp(by, "mesh") ? cm : !strcmp(by, "category") ? ccat : -1;
    /* distinct keys */
    key *keys = NULL;
    int nk = 0, cap = 0;
    for (int i = 0; i < nrows; i++) {
        const row *r = &rows[i];
        const char *g = gcol >= 0 ? str(r, gcol) : "all";
        double s = num(r, cs);
        /* a union curve (sirvdb:best, settings MODEL@K) has no per-setting median */
        if (isnan(s) && *str(r, cs)) continue;
        int k;
        for (k = 0; k < nk; k++)
            if (!strcmp(keys[k].group, g) && !strcmp(keys[k].codec, str(r, cc)) &&
                (keys[k].setting == s || (isnan(s) && isnan(keys[k].setting))))
                break;
        if (k == nk) {
            if (nk == cap) {
                cap = cap ? 2 * cap : 64;
                keys = realloc(keys, (size_t)cap * sizeof *keys);
            }
            keys[nk++] = (key){g, str(r, cc), s};
        }
    }
    if (curves) printf("group\tcodec\tsetting\tn\tbytes\tsurface_chamfer_l1\tchamfer_l1\n");
    else {
        printf("| codec | setting | meshes | bytes median | bytes mean | encode s median | decode s median |"
               " surf CD median | surf F median | surf Hausdorff median | paper CD median | paper F median |"
               " normal cons. median |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    }
    /* sort: group, codec, setting */
    for (int a = 0; a < nk; a++)
        for (int b = a + 1; b < nk; b++) {
            int c = strcmp(keys[a].group, keys[b].group);
            if (!c) c = strcmp(keys[a].codec, keys[b].codec);
            if (!c) c = keys[a].setting > keys[b].setting ? 1 : keys[a].setting < keys[b].setting ? -1 : 0;
            if (c > 0) {
                key t = keys[a];
                keys[a] = keys[b];
                keys[b] = t;
            }
        }
    double *v = malloc(sizeof(double) * (size_t)(nrows + 1));
    for (int k = 0; k < nk; k++) {
        if (!strcmp(keys[k].codec, "floor") && curves) continue;
        int sel[8192], n = 0;
        for (int i = 0; i < nrows && n < 8192; i++) {
            const row *r = &rows[i];
            const char *g = gcol >= 0 ? str(r, gcol) : "all";
            double s = num(r, cs);
            if (!strcmp(g, keys[k].group) && !strcmp(str(r, cc), keys[k].codec) &&
                (s == keys[k].setting || (isnan(s) && !*str(r, cs) && isnan(keys[k].setting))))
                sel[n++] = i;
        }
        int nb = 0;
        for (int i = 0; i < n; i++)
            if (isfinite(num(&rows[sel[i]], cb))) v[nb++] = num(&rows[sel[i]], cb);
        double bmean = mean(v, nb), bmed = median(v, nb);
        if (curves) {
            printf("%s\t%s\t%g\t%d\t%.6g\t%.6g\t%.6g\n", keys[k].group, keys[k].codec, keys[k].setting, n, bmed,
                   med_col(sel, n, v, mc[0]), med_col(sel, n, v, mc[3]));
        } else {
            printf("| %s | %g | %d | %.0f | %.0f | %.3f | %.3f | %.3g | %.3f | %.3g | %.3g | %.3f | %.3f |\n",
                   keys[k].codec, keys[k].setting, n, bmed, bmean, med_col(sel, n, v, ce), med_col(sel, n, v, cdd), med_col(sel, n, v, mc[0]), med_col(sel, n, v, mc[1]),
                   med_col(sel, n, v, mc[2]), med_col(sel, n, v, mc[3]), med_col(sel, n, v, mc[4]), med_col(sel, n, v, mc[5]));
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 2 && !strcmp(argv[1], "--self-test")) return self_test();
    if (argc >= 2 && !strcmp(argv[1], "bd")) return cmd_bd(argc - 2, argv + 2);
    if (argc >= 2 && !strcmp(argv[1], "summary")) return cmd_summary(argc - 2, argv + 2, 0);
    if (argc >= 2 && !strcmp(argv[1], "curves")) return cmd_summary(argc - 2, argv + 2, 1);
    fprintf(stderr, "usage: bdrate --self-test | bd RD.tsv [options] | summary RD.tsv | curves RD.tsv [--by G]\n");
    return 2;
}
