#include "surface.h"

#include <stdio.h>

#include "error.h"
#include "mesh_io.h"
#include "path_util.h"
#include "sirvdb_vdb.h"
#include "smc.h"

int sv_surface_read(const char *path, sv_mesh *m)
{
    int rc = sv_path_has_ext(path, ".vdb") ? sv_vdb_file_to_mesh(path, m) : sv_mesh_read(path, m);
    if (rc) return -1;
    if (sv_mesh_validate(m, path)) {
        sv_mesh_free(m);
        return -1;
    }
    return 0;
}

int sv_surface_to_sir(const char *path, const sv_sdf_opts *o, sv_sir *sir, size_t *nverts)
{
    sv_sdf_opts so;
    if (o) so = *o;
    else sv_sdf_defaults(&so);
    sv_mesh m = {0};
    if (nverts) *nverts = 0;
    if (sv_path_has_ext(path, ".vdb")) {
        sv_levelset ls;
        if (sv_vdb_read(path, NULL, &ls)) return -1;
        int r = (so.res == 0 || so.res == ls.res) ? sv_levelset_to_sir(&ls, sir) : 1;
        if (r == 1 && so.res == 0) r = sv_foreign_to_sir(&ls, so.band, sir); /* at its own voxels */
        if (r != 1) { /* ours or a foreign one taken as it is (or an error) */
            sv_levelset_free(&ls);
            return r;
        }
        /* another K, or a foreign one that does not fit: resample through the zero surface */
        r = sv_smc(ls.n, ls.ijk, ls.value, ls.xform, 0, &m);
        sv_levelset_free(&ls);
        if (r) return -1;
        if (m.nfaces == 0) {
            sv_mesh_free(&m);
            return sv_fail("%s: the level set has no zero crossing (empty surface)", path);
        }
    } else {
        if (sv_mesh_read(path, &m)) return -1;
        if (sv_mesh_validate(&m, path)) {
            sv_mesh_free(&m);
            return -1;
        }
        if (nverts) *nverts = m.nverts;
    }
    if (so.res == 0) {
        sv_sdf_opts d;
        sv_sdf_defaults(&d);
        so.res = d.res;
    }
    int rc = sv_mesh_to_sir(&m, &so, sir, NULL);
    sv_mesh_free(&m);
    return rc;
}

int sv_sir_mesh(const sv_sir *s, sv_mesh *m)
{
    sv_levelset ls;
    if (sv_sir_to_levelset(s, &ls)) return -1;
    int rc = sv_smc(ls.n, ls.ijk, ls.value, ls.xform, 0, m);
    sv_levelset_free(&ls);
    return rc;
}

int sv_sir_write(const char *path, const sv_sir *s, const sv_vdb_out *vo, size_t *faces)
{
    if (faces) *faces = 0;
    if (sv_path_has_ext(path, ".vdb")) {
        sv_levelset ls;
        if (sv_sir_to_levelset(s, &ls)) return -1;
        if (vo && vo->grid_name) snprintf(ls.name, sizeof ls.name, "%s", vo->grid_name);
        if (vo) ls.half_width = vo->half_width;
        int rc = sv_vdb_write(path, &ls);
        sv_levelset_free(&ls);
        return rc;
    }
    if (!sv_mesh_writable_ext(path)) return sv_fail("%s: output must end in .vdb, .obj, .ply or .stl", path);
    sv_mesh mesh = {0};
    int rc = sv_sir_mesh(s, &mesh);
    if (!rc && mesh.nfaces == 0) rc = sv_fail("the decoded field has no zero crossing (empty surface)");
    if (faces) *faces = mesh.nfaces;
    if (!rc) rc = sv_mesh_write(path, &mesh);
    sv_mesh_free(&mesh);
    return rc;
}
