/* Double-precision twins of the layer forwards (tests/twin.h). */
#include "twin.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

void d_sconv3(const int32_t *kmap, size_t n, const double *in, int cin, const double *w,
              const double *b, int cout, double *out)
{
    for (size_t i = 0; i < n; i++)
        for (int o = 0; o < cout; o++) {
            double acc = b[o];
            for (int k = 0; k < 27; k++) {
                int32_t j = kmap[i * 27 + (size_t)k];
                if (j >= 0)
                    for (int c = 0; c < cin; c++)
                        acc += in[(size_t)j * cin + c] * w[((size_t)k * cin + c) * cout + o];
            }
            out[i * cout + o] = acc;
        }
}

void d_lin(size_t n, const double *in, int cin, const double *w, const double *b, int cout,
           double *out)
{
    for (size_t i = 0; i < n; i++)
        for (int o = 0; o < cout; o++) {
            double acc = b[o];
            for (int c = 0; c < cin; c++) acc += in[i * cin + c] * w[c * cout + o];
            out[i * cout + o] = acc;
        }
}

void d_relu(size_t count, const double *in, double *out)
{
    for (size_t i = 0; i < count; i++) out[i] = in[i] > 0.0 ? in[i] : 0.0;
}

void d_down(const int32_t *map, size_t nout, const double *in, int cin, const double *w,
            const double *b, int cout, double *out)
{
    for (size_t p = 0; p < nout; p++)
        for (int o = 0; o < cout; o++) {
            double acc = b[o];
            for (int t = 0; t < 8; t++) {
                int32_t j = map[p * 8 + (size_t)t];
                if (j >= 0)
                    for (int c = 0; c < cin; c++)
                        acc += in[(size_t)j * cin + c] * w[((size_t)t * cin + c) * cout + o];
            }
            out[p * cout + o] = acc;
        }
}

void d_up(const int32_t *map, size_t nout, const double *in, int cin, const double *w,
          const double *b, int cout, double *out)
{
    for (size_t q = 0; q < nout; q++)
        for (int o = 0; o < cout; o++) {
            size_t p = (size_t)map[2 * q], t = (size_t)map[2 * q + 1];
            double acc = b[o];
            for (int c = 0; c < cin; c++) acc += in[p * cin + c] * w[(t * cin + c) * cout + o];
            out[q * cout + o] = acc;
        }
}

int test_shell(sv_sparse *s, double c, double r)
{
    double tau = sqrt(3.0);
    int hi = (int)ceil(c + r + tau) + 1;
    size_t n = 0, cap = 1024;
    s->c = 1;
    s->coords = malloc(cap * 3 * sizeof *s->coords);
    s->feats = malloc(cap * sizeof *s->feats);
    if (!s->coords || !s->feats) return -1;
    for (int x = 0; x <= hi; x++)
        for (int y = 0; y <= hi; y++)
            for (int z = 0; z <= hi; z++) {
                double d = sqrt((x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c)) - r;
                if (fabs(d) >= tau) continue;
                if (n == cap) {
                    cap *= 2;
                    int32_t *nc = realloc(s->coords, cap * 3 * sizeof *s->coords);
                    float *nf = nc ? realloc(s->feats, cap * sizeof *s->feats) : NULL;
                    if (nc) s->coords = nc;
                    if (nf) s->feats = nf;
                    if (!nc || !nf) return -1;
                }
                s->coords[3 * n] = x, s->coords[3 * n + 1] = y, s->coords[3 * n + 2] = z;
                double t = d / tau;
                s->feats[n++] = (float)(t < -1 ? -1 : t > 1 ? 1 : t);
            }
    s->n = n;
    return 0;
}

void *test_xmalloc(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p) {
        printf("FAIL out of memory\n");
        exit(1);
    }
    return p;
}
