/* `sirvdb mesh2vdb` and `sirvdb vdb2mesh`: between meshes and SIR level sets. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "error.h"
#include "mesh_io.h"
#include "path_util.h"
#include "sdf.h"
#include "sir.h"
#include "sirvdb_vdb.h"
#include "smc.h"

static const char mesh2vdb_help[] =
    "usage: sirvdb mesh2vdb IN OUT.vdb [--res K] [--band B] [--sign METHOD] [--no-trim] [--threads N]\n"
    "\n"
    "Converts a mesh (.obj .ply .off .stl) into a narrow-band signed distance field stored\n"
    "as an OpenVDB level set in the mesh's own coordinates.\n"
    "\n"
    "  --res K        grid points per axis over the normalised bounding box (16..2048, default 256)\n"
    "  --band B       keep points closer than B voxel diagonals to the surface (default 1.0)\n"
    "  --sign METHOD  inside/outside test: pseudonormal (default; local, never floods across\n"
    "                 open or multi-part meshes), winding (generalised winding number) or\n"
    "                 rays (ray parity, majority of three directions, as the paper)\n"
    "  --no-trim      keep grid points past open boundaries (the plain band of Eq. 1;\n"
    "                 by default they are dropped so open surfaces grow no skirt)\n"
    "  --threads N    worker threads (default: all cores)\n"
    "  --half-width W also rebuild the grid as a standard level set of half width W voxels\n"
    "                 with OpenVDB's tools (OpenVDB and Houdini expect 3); default: our band\n"
    "                 with its exact distances\n"
    "  --grid-name NAME  the grid's name (default surface; Blender's Volume to Mesh wants\n"
    "                 density)\n"
    "  --quiet        print nothing but errors\n";

int cmd_mesh2vdb(int argc, char **argv)
{
    const char *cmd = "mesh2vdb", *pos[2] = {NULL, NULL};
    int npos = 0, quiet = 0;
    double half_width = 0;
    const char *grid_name = NULL;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        long l;
        if (cli_is_help(a)) {
            fputs(mesh2vdb_help, stdout);
            return 0;
        } else if (strcmp(a, "--half-width") == 0) {
            if (cli_double(cmd, a, v, 0, 64, &half_width)) return 2;
            i++;
        } else if (strcmp(a, "--grid-name") == 0) {
            if (!v || !*v || strlen(v) > 63) return cli_usage_error(cmd, "--grid-name needs a name of 1 to 63 bytes");
            grid_name = v;
            i++;
        } else if (strcmp(a, "--res") == 0) {
            if (cli_int(cmd, a, v, SV_RES_MIN, SV_RES_MAX, &l)) return 2;
            o.res = (int)l;
            i++;
        } else if (strcmp(a, "--band") == 0) {
            if (cli_double(cmd, a, v, 0.05, 16, &o.band)) return 2;
            i++;
        } else if (strcmp(a, "--sign") == 0) {
            int m = v ? sv_sign_parse(v) : -1;
            if (m < 0) return cli_usage_error(cmd, "--sign must be pseudonormal, winding or rays");
            o.sign = (sv_sign_method)m;
            i++;
        } else if (strcmp(a, "--threads") == 0) {
            if (cli_int(cmd, a, v, 1, 256, &l)) return 2;
            o.threads = (int)l;
            i++;
        } else if (strcmp(a, "--no-trim") == 0) {
            o.trim_open = 0;
        } else if (strcmp(a, "--quiet") == 0) {
            quiet = 1;
        } else if (cli_positional(cmd, a, pos, &npos, 2)) {
            return 2;
        }
    }
    if (npos != 2) return cli_usage_error(cmd, "needs an input mesh and an output .vdb");
    if (!sv_path_has_ext(pos[1], ".vdb"))
        return cli_usage_error(cmd, "the output must be a .vdb file, got '%s'", pos[1]);
    if (sv_output_ok(pos[1])) return cli_report(cmd);

    o.progress = !quiet && isatty(2);
    double t0 = sv_now();
    sv_mesh m;
    if (sv_mesh_read(pos[0], &m)) return cli_report(cmd);
    if (sv_mesh_validate(&m, pos[0])) {
        sv_mesh_free(&m);
        return cli_report(cmd);
    }
    double t1 = sv_now();
    sv_sir sir;
    sv_sdf_stats st;
    int rc = sv_mesh_to_sir(&m, &o, &sir, &st);
    double t2 = sv_now();
    size_t nfaces = m.nfaces;
    sv_mesh_free(&m);
    if (rc) return cli_report(cmd);
    if (sir.n == 0) {
        sv_sir_free(&sir);
        sv_fail("no grid point lies within the band (try a larger --band or --res)");
        return cli_report(cmd);
    }
    sv_levelset ls;
    rc = sv_sir_to_levelset(&sir, &ls);
    if (!rc) {
        ls.half_width = half_width;
        if (grid_name) snprintf(ls.name, sizeof ls.name, "%s", grid_name);
        rc = sv_vdb_write(pos[1], &ls);
    }
    double t3 = sv_now();
    if (!rc && !quiet) {
        printf("%s: %zu faces -> %zu voxels at K=%d (band %.3g, sign %s), voxel size %.6g\n", pos[0], nfaces,
               sir.n, o.res, o.band, sv_sign_name(o.sign), ls.voxel_size);
        if (st.faces_reoriented)
            printf("  %zu faces disagreed with their neighbours' orientation and were turned\n", st.faces_reoriented);
        printf("  read %.3f s, sdf %.3f s (%zu cells, %zu points tested), write %.3f s; %s: %lld bytes\n",
               t1 - t0, t2 - t1, st.cells_tested, st.points_tested, t3 - t2, pos[1], sv_file_size(pos[1]));
    }
    sv_levelset_free(&ls);
    sv_sir_free(&sir);
    return rc ? cli_report(cmd) : 0;
}

static const char vdb2mesh_help[] =
    "usage: sirvdb vdb2mesh IN.vdb OUT.(obj|ply|stl) [--grid NAME] [--threads N] [--quiet]\n"
    "\n"
    "Extracts the zero surface of a float level set (ours, or any tool's) with sparse\n"
    "marching cubes, in the grid's world coordinates, faces oriented outward.\n"
    "\n"
    "  --grid NAME    the grid to read (default: the first float grid)\n"
    "  --threads N    worker threads (default: all cores)\n"
    "  --quiet        print nothing but errors\n";

int cmd_vdb2mesh(int argc, char **argv)
{
    const char *cmd = "vdb2mesh", *pos[2] = {NULL, NULL}, *grid = NULL;
    int npos = 0, quiet = 0, threads = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        long l;
        if (cli_is_help(a)) {
            fputs(vdb2mesh_help, stdout);
            return 0;
        } else if (strcmp(a, "--grid") == 0) {
            if (!v) return cli_usage_error(cmd, "--grid needs a name");
            grid = v;
            i++;
        } else if (strcmp(a, "--threads") == 0) {
            if (cli_int(cmd, a, v, 1, 256, &l)) return 2;
            threads = (int)l;
            i++;
        } else if (strcmp(a, "--quiet") == 0) {
            quiet = 1;
        } else if (cli_positional(cmd, a, pos, &npos, 2)) {
            return 2;
        }
    }
    if (npos != 2) return cli_usage_error(cmd, "needs an input .vdb and an output mesh");
    if (!sv_mesh_writable_ext(pos[1]))
        return cli_usage_error(cmd, "the output must be an .obj, .ply or .stl file, got '%s'", pos[1]);
    if (sv_output_ok(pos[1])) return cli_report(cmd);

    double t0 = sv_now();
    sv_levelset ls;
    if (sv_vdb_read(pos[0], grid, &ls)) return cli_report(cmd);
    double t1 = sv_now();
    sv_mesh m;
    int rc = sv_smc(ls.n, ls.ijk, ls.value, ls.xform, threads, &m);
    double t2 = sv_now();
    if (!rc && m.nfaces == 0) {
        sv_mesh_free(&m);
        rc = sv_fail("%s: the level set has no zero crossing (empty surface)", pos[0]);
    }
    if (!rc) rc = sv_mesh_write(pos[1], &m);
    double t3 = sv_now();
    if (!rc && !quiet) {
        printf("%s: %zu voxels -> %zu vertices, %zu faces\n", pos[0], ls.n, m.nverts, m.nfaces);
        printf("  read %.3f s, marching cubes %.3f s, write %.3f s; %s: %lld bytes\n", t1 - t0, t2 - t1,
               t3 - t2, pos[1], sv_file_size(pos[1]));
    }
    if (!rc) sv_mesh_free(&m);
    sv_levelset_free(&ls);
    return rc ? cli_report(cmd) : 0;
}
