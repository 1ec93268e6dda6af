#include "sir.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "parallel.h"
#include "smc.h"

double sv_sir_spacing(int res) { return 2.0 / (res - 1); }

double sv_sir_tau(int res, double band) { return band * 1.7320508075688772 * sv_sir_spacing(res); }

void sv_sir_free(sv_sir *s)
{
    free(s->ijk);
    free(s->dist);
    memset(s, 0, sizeof *s);
}

int sv_sir_to_levelset(const sv_sir *s, sv_levelset *ls)
{
    memset(ls, 0, sizeof *ls);
    double unit = sv_norm_unit(&s->norm), h = sv_sir_spacing(s->res);
    ls->n = s->n;
    ls->ijk = malloc((s->n ? s->n : 1) * 3 * sizeof(int32_t));
    ls->value = malloc((s->n ? s->n : 1) * sizeof(float));
    if (!ls->ijk || !ls->value) {
        sv_levelset_free(ls);
        return sv_fail("out of memory for %zu voxels", s->n);
    }
    memcpy(ls->ijk, s->ijk, s->n * 3 * sizeof(int32_t));
    for (size_t i = 0; i < s->n; i++) ls->value[i] = (float)(s->dist[i] * unit);
    /* index i -> normalised -1 + i h -> world c + (-1 + i h) * unit */
    ls->voxel_size = h * unit;
    for (int r = 0; r < 3; r++) {
        ls->xform[4 * r + r] = ls->voxel_size;
        ls->xform[4 * r + 3] = s->norm.center[r] - unit;
    }
    ls->background = sv_sir_tau(s->res, s->band) * unit;
    strcpy(ls->name, "surface");
    ls->has_meta = 1;
    memcpy(ls->center, s->norm.center, sizeof ls->center);
    ls->scale = s->norm.scale;
    ls->res = s->res;
    ls->band = s->band;
    strcpy(ls->version, "sirvdb " SIRVDB_VERSION);
    return 0;
}

int sv_levelset_to_sir(const sv_levelset *ls, sv_sir *out)
{
    memset(out, 0, sizeof *out);
    if (!ls->has_meta || ls->res < SV_RES_MIN || ls->res > SV_RES_MAX || !(ls->band > 0.0) ||
        !(ls->scale > 0.0))
        return 1;
    sv_sir s = {.res = ls->res, .band = ls->band};
    memcpy(s.norm.center, ls->center, sizeof s.norm.center);
    s.norm.scale = ls->scale;
    double unit = sv_norm_unit(&s.norm), h = sv_sir_spacing(s.res), vs = h * unit;
    for (int r = 0; r < 3; r++) /* our transform: uniform voxel size, origin at -1 */
        for (int c = 0; c < 4; c++) {
            double want = c == 3 ? s.norm.center[r] - unit : c == r ? vs : 0.0;
            if (fabs(ls->xform[4 * r + c] - want) > 1e-9 * (fabs(want) + unit)) return 1;
        }
    for (size_t i = 0; i < 3 * ls->n; i++)
        if (ls->ijk[i] < 0 || ls->ijk[i] >= s.res) return 1;
    s.ijk = malloc((ls->n ? ls->n : 1) * 3 * sizeof *s.ijk);
    s.dist = malloc((ls->n ? ls->n : 1) * sizeof *s.dist);
    if (!s.ijk || !s.dist) {
        sv_sir_free(&s);
        return sv_fail("out of memory for %zu voxels", ls->n);
    }
    /* the band: all of a file mesh2vdb wrote; a wider one (--half-width) is trimmed to it */
    double tau = sv_sir_tau(s.res, s.band);
    for (size_t i = 0; i < ls->n; i++) {
        double d = ls->value[i] / unit;
        if (!(fabs(d) < tau * (1.0 + 1e-6))) continue; /* (float storage rounds at the edge) */
        memcpy(s.ijk + 3 * s.n, ls->ijk + 3 * i, 3 * sizeof *s.ijk);
        s.dist[s.n++] = (float)d;
    }
    *out = s;
    return 0;
}

int sv_vdb_file_to_mesh(const char *path, sv_mesh *out)
{
    sv_levelset ls;
    if (sv_vdb_read(path, NULL, &ls)) return -1;
    int rc = sv_smc(ls.n, ls.ijk, ls.value, ls.xform, 0, out);
    sv_levelset_free(&ls);
    if (rc == 0 && out->nfaces == 0) {
        sv_mesh_free(out);
        return sv_fail("%s: the level set has no zero crossing (empty surface)", path);
    }
    return rc;
}
