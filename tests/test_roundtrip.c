/* mesh -> SIR -> level set -> sparse marching cubes, measured with the surface protocol
 * of sirvdb eval against the input: closed shapes come back within a small fraction of
 * a voxel, open shapes (a sphere with its cap cut off, a single plane) stay on the input
 * surface (no spurious sheets or blobs) and are covered completely. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "error.h"
#include "mesh_io.h"
#include "metrics.h"
#include "sdf.h"
#include "shapes.h"
#include "smc.h"

/* Runs the round trip at K with the given sign method; returns the metrics in units of h. */
static sv_metrics roundtrip(const sv_mesh *m, int K, sv_sign_method sign)
{
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = K;
    o.sign = sign;
    sv_sir s;
    sv_levelset ls;
    sv_mesh out;
    sv_metrics r;
    memset(&r, 0, sizeof r);
    if (sv_mesh_to_sir(m, &o, &s, NULL) || sv_sir_to_levelset(&s, &ls)) {
        CHECK(0, "%s", sv_last_error());
        return r;
    }
    CHECK(sv_smc(ls.n, ls.ijk, ls.value, ls.xform, 0, &out) == 0, "%s", sv_last_error());
    sv_eval_opts eo = sv_eval_defaults();
    eo.samples = 20000;
    CHECK(sv_eval(m, &out, &eo, &r) == 0, "%s", sv_last_error());
    double h = sv_sir_spacing(K);
    r.surface_chamfer_l1 /= h;
    r.surface_ref_to_test /= h;
    r.surface_test_to_ref /= h;
    r.surface_hausdorff /= h;
    r.surface_hausdorff_ref_to_test /= h;
    r.surface_hausdorff_test_to_ref /= h;
    sv_mesh_free(&out);
    sv_levelset_free(&ls);
    sv_sir_free(&s);
    return r;
}

static void report(const char *name, int K, sv_sign_method sign, const sv_metrics *r)
{
    printf("  %-16s K=%-3d %-12s surface CD %.4f h (ref->test %.4f, test->ref %.4f), Hausdorff %.3f h / "
           "%.3f h, precision %.4f\n", name, K, sv_sign_name(sign), r->surface_chamfer_l1, r->surface_ref_to_test,
           r->surface_test_to_ref, r->surface_hausdorff_ref_to_test, r->surface_hausdorff_test_to_ref,
           r->surface_precision);
}

/* Closed shapes: every sign method reproduces the surface, on average within a sliver
 * of a voxel. */
static void closed(const char *name, const sv_mesh *m, int K)
{
    for (int s = 0; s < SV_SIGN_COUNT; s++) {
        sv_metrics r = roundtrip(m, K, (sv_sign_method)s);
        report(name, K, (sv_sign_method)s, &r);
        CHECK(r.surface_chamfer_l1 < 0.05, "%s %s: surface Chamfer %.4f h", name, sv_sign_name(s), r.surface_chamfer_l1);
        /* marching cubes cuts sharp edges and corners: up to about half a voxel diagonal */
        CHECK(r.surface_hausdorff < 1.0, "%s %s: Hausdorff %.3f h", name, sv_sign_name(s), r.surface_hausdorff);
    }
}

/* Open shapes with the default sign: no output away from the input (no spurious sheets
 * or blobs: on average well under a voxel, and for resolved shapes at most a skirt of
 * one band width past an open boundary), and, where the shape is resolved (thin = 0),
 * the input covered within a voxel. */
static void open_shape(const char *name, const sv_mesh *m, int K, int thin, double min_precision)
{
    sv_sdf_opts def;
    sv_sdf_defaults(&def);
    sv_metrics r = roundtrip(m, K, def.sign);
    report(name, K, def.sign, &r);
    double tau_h = sv_sir_tau(K, 1.0) / sv_sir_spacing(K);
    CHECK(r.surface_test_to_ref < 0.15, "%s: output on average %.4f h from the input", name, r.surface_test_to_ref);
    CHECK(r.surface_precision > min_precision, "%s: only %.3f of the output within 0.005 of the input", name,
          r.surface_precision);
    if (!thin) {
        CHECK(r.surface_hausdorff_test_to_ref <= tau_h, "%s: output %.3f h from the input (band %.3f h)", name,
              r.surface_hausdorff_test_to_ref, tau_h);
        CHECK(r.surface_hausdorff_ref_to_test < 1.0, "%s: input %.3f h from the output", name,
              r.surface_hausdorff_ref_to_test);
        CHECK(r.surface_chamfer_l1 < 0.1, "%s: surface Chamfer %.4f h", name, r.surface_chamfer_l1);
    }
}

int main(int argc, char **argv)
{
    const char *meshes = argc > 1 ? argv[1] : "../shared/meshes";
    sv_mesh m;
    shape_sphere(&m, 1.0, 48, 24, 2.0);
    closed("sphere", &m, 64);
    sv_mesh_free(&m);
    shape_torus(&m, 1.0, 0.3, 64, 24);
    closed("torus", &m, 96);
    sv_mesh_free(&m);
    double lo[3] = {-1, -0.6, -0.4}, hi[3] = {1, 0.6, 0.45};
    shape_box(&m, lo, hi, 3);
    closed("box", &m, 64);
    sv_mesh_free(&m);

    shape_sphere(&m, 1.0, 48, 24, 0.5);
    open_shape("open sphere", &m, 64, 0, 0.9);
    sv_mesh_free(&m);
    shape_plane(&m, 1.0, 0.0137, 8);
    open_shape("plane", &m, 64, 0, 0.99);
    sv_mesh_free(&m);
    char path[1024];
    snprintf(path, sizeof path, "%s/test/animals__0ad-crow.ply", meshes);
    if (sv_mesh_read(path, &m) == 0) {
        /* its wings are thinner than a voxel at K = 128: parts vanish, none may appear;
         * its 98 boundary edges each grow a skirt of up to tau (measured precision 0.884) */
        open_shape("0ad-crow (open)", &m, 128, 1, 0.85);
        sv_mesh_free(&m);
    } else {
        printf("  skip: %s\n", sv_last_error());
    }
    return check_result("test_roundtrip");
}
