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
