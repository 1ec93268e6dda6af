/* vdb/sirvdb_vdb: round trip of a level set (bit-exact), rejection of what is not one,
 * atomic writes, and what the OpenVDB tools (vdb_print, vdb_tool) see in our files. */
#include <dirent.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "check.h"
#include "error.h"
#include "sirvdb_vdb.h"

static char dir[256];

typedef char path_buf[512];

/* dir/name, written into buf. */
static const char *in_dir(path_buf buf, const char *name)
{
    snprintf(buf, sizeof(path_buf), "%s/%s", dir, name);
    return buf;
}

static int has_tool(const char *tool)
{
    char cmd[128];
    snprintf(cmd, sizeof cmd, "command -v %s >/dev/null 2>&1", tool);
    return system(cmd) == 0;
}

/* Runs a printf-formatted shell command with its output discarded; 1 on exit status 0. */
#ifdef __GNUC__
__attribute__((format(printf, 1, 2)))
#endif
static int run_quiet(const char *fmt, ...)
{
    char cmd[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    strncat(cmd, " >/dev/null 2>&1", sizeof cmd - strlen(cmd) - 1);
    return system(cmd) == 0;
}

static int file_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

static int count_tmp_files(const char *d)
{
    DIR *dp = opendir(d);
    if (!dp) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(dp)))
        if (strstr(e->d_name, ".sirvdb-tmp-")) n++;
    closedir(dp);
    return n;
}

/* A sphere's narrow band: every grid point with |d| < tau, d the exact signed distance. */
static const double H = 0.02, RADIUS = 0.25;
static const double T[3] = {-0.37, 0.115, -1.25}; /* index (0,0,0) in world units */
static const double C[3] = {-0.05, 0.42, -0.9};   /* sphere center, world units */

static void sphere_levelset(sv_levelset *ls)
{
    const double tau = sqrt(3.0) * H;
    int lo[3], hi[3];
    for (int a = 0; a < 3; a++) {
        lo[a] = (int)floor((C[a] - RADIUS - tau - T[a]) / H) - 1;
        hi[a] = (int)ceil((C[a] + RADIUS + tau - T[a]) / H) + 1;
    }
    size_t cap = (size_t)(hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1);
    memset(ls, 0, sizeof *ls);
    ls->ijk = malloc(3 * cap * sizeof *ls->ijk);
    ls->value = malloc(cap * sizeof *ls->value);
    if (!ls->ijk || !ls->value) {
        printf("out of memory\n");
        exit(1);
    }
    for (int i = lo[0]; i <= hi[0]; i++)
        for (int j = lo[1]; j <= hi[1]; j++)
            for (int k = lo[2]; k <= hi[2]; k++) {
                double x = T[0] + i * H - C[0], y = T[1] + j * H - C[1], z = T[2] + k * H - C[2];
                double d = sqrt(x * x + y * y + z * z) - RADIUS;
                if (fabs(d) >= tau) continue;
                int32_t *p = ls->ijk + 3 * ls->n;
                p[0] = i, p[1] = j, p[2] = k;
                ls->value[ls->n++] = (float)d;
            }
    ls->xform[0] = ls->xform[5] = ls->xform[10] = H;
    ls->xform[3] = T[0], ls->xform[7] = T[1], ls->xform[11] = T[2];
    ls->voxel_size = H;
    ls->background = tau;
    ls->has_meta = 1;
    ls->center[0] = 1.5, ls->center[1] = -2.25, ls->center[2] = 3.125;
    ls->scale = 7.5;
    ls->res = 256;
    ls->band = 1.0;
    snprintf(ls->version, sizeof ls->version, "0.1.0-test");
}

typedef struct voxel {
    int32_t ijk[3];
    float value;
} voxel;

static int voxel_cmp(const void *a, const void *b)
{
    const int32_t *p = ((const voxel *)a)->ijk, *q = ((const voxel *)b)->ijk;
    for (int i = 0; i < 3; i++)
        if (p[i] != q[i]) return p[i] < q[i] ? -1 : 1;
    return 0;
}

static voxel *sorted_voxels(const sv_levelset *ls)
{
    voxel *v = malloc((ls->n ? ls->n : 1) * sizeof *v);
    if (!v) {
        printf("out of memory\n");
        exit(1);
    }
    for (size_t i = 0; i < ls->n; i++) {
        memcpy(v[i].ijk, ls->ijk + 3 * i, sizeof v[i].ijk);
        v[i].value = ls->value[i];
    }
    qsort(v, ls->n, sizeof *v, voxel_cmp);
    return v;
}

static void check_same_voxels(const sv_levelset *a, const sv_levelset *b)
{
    CHECK(a->n == b->n, "%zu voxels written, %zu read", a->n, b->n);
    if (a->n != b->n) return;
    voxel *va = sorted_voxels(a), *vb = sorted_voxels(b);
    size_t bad = 0;
    for (size_t i = 0; i < a->n; i++)
        if (voxel_cmp(va + i, vb + i) || memcmp(&va[i].value, &vb[i].value, sizeof(float))) {
            if (!bad)
                printf("first difference at sorted voxel %zu: (%d %d %d)=%.9g vs (%d %d %d)=%.9g\n",
                       i, va[i].ijk[0], va[i].ijk[1], va[i].ijk[2], va[i].value, vb[i].ijk[0],
                       vb[i].ijk[1], vb[i].ijk[2], vb[i].value);
            bad++;
        }
    CHECK(bad == 0, "%zu voxels differ", bad);
    free(va);
    free(vb);
}

static void test_round_trip(const sv_levelset *ls, const char *path)
{
    CHECK(sv_vdb_write(path, ls) == 0, "write: %s", sv_last_error());
    CHECK(count_tmp_files(dir) == 0, "temporary file left behind");

    sv_levelset r;
    int rc = sv_vdb_read(path, NULL, &r);
    CHECK(rc == 0, "read: %s", sv_last_error());
    if (rc) return;
    check_same_voxels(ls, &r);
    CHECK(memcmp(r.xform, ls->xform, sizeof r.xform) == 0, "transform differs");
    CHECK(r.voxel_size == H, "voxel size %.17g", r.voxel_size);
    CHECK(r.background == (double)(float)ls->background, "background %.17g", r.background);
    CHECK(strcmp(r.name, "surface") == 0, "default name is \"%s\"", r.name);
    CHECK(r.has_meta == 1, "metadata missing");
    CHECK(memcmp(r.center, ls->center, sizeof r.center) == 0, "center differs");
    CHECK(r.scale == ls->scale && r.res == ls->res && r.band == ls->band,
          "scale %g res %d band %g", r.scale, r.res, r.band);
    CHECK(strcmp(r.version, ls->version) == 0, "version \"%s\"", r.version);

    /* The tree order is canonical: writing what was read gives it back in the same order. */
    path_buf again;
    in_dir(again, "again.vdb");
    snprintf(r.name, sizeof r.name, "again");
    CHECK(sv_vdb_write(again, &r) == 0, "rewrite: %s", sv_last_error());
    sv_levelset r2;
    CHECK(sv_vdb_read(again, "again", &r2) == 0, "reread: %s", sv_last_error());
    CHECK(r2.n == r.n && memcmp(r2.ijk, r.ijk, 3 * r.n * sizeof *r.ijk) == 0 &&
              memcmp(r2.value, r.value, r.n * sizeof *r.value) == 0,
          "order changed on rewrite");
    sv_levelset_free(&r2);
    remove(again);

    /* Signed flood fill: inactive points read -background inside, +background outside. */
    const float bg = (float)ls->background;
    int32_t inside[3], outside[3] = {100000, -100000, 7};
    for (int a = 0; a < 3; a++) inside[a] = (int32_t)lround((C[a] - T[a]) / H);
    float v = 0;
    CHECK(sv_vdb_sample_value(path, inside, &v) == 0 && v == -bg, "center reads %g", v);
    CHECK(sv_vdb_sample_value(path, outside, &v) == 0 && v == bg, "far point reads %g", v);
    CHECK(sv_vdb_sample_value(path, r.ijk, &v) == 0 && v == r.value[0], "active voxel reads %g",
          v);
    sv_levelset_free(&r);
    CHECK(r.ijk == NULL && r.value == NULL && r.n == 0, "free does not zero");

    sv_vdb_grid_info info[4];
    int ng = sv_vdb_list(path, info, 4);
    CHECK(ng == 1, "list gives %d grids: %s", ng, sv_last_error());
    if (ng == 1) {
        CHECK(strcmp(info[0].name, "surface") == 0, "name %s", info[0].name);
        CHECK(strcmp(info[0].grid_class, "level set") == 0, "class %s", info[0].grid_class);
        CHECK(strcmp(info[0].value_type, "float") == 0, "type %s", info[0].value_type);
        CHECK(info[0].voxel_size[0] == H && info[0].voxel_size[2] == H, "voxel size %g",
              info[0].voxel_size[0]);
        CHECK(info[0].active_voxels == ls->n, "active %llu",
              (unsigned long long)info[0].active_voxels);
        CHECK(fabs(info[0].band_voxels - sqrt(3.0)) < 1e-6, "band %g", info[0].band_voxels);
        CHECK(strstr(info[0].meta, "sirvdb_res=256") && strstr(info[0].meta, "sirvdb_band=1") &&
                  strstr(info[0].meta, "sirvdb_version=0.1.0-test"),
              "meta \"%s\"", info[0].meta);
    }
}

/* vdb_print -l prints "Number of active voxels:       6,832" (thousands separators) and,
 * among the grid metadata, "class: level set". */
static void test_vdb_print(const char *path, size_t n)
{
    if (!has_tool("vdb_print")) {
        printf("skip: vdb_print not installed\n");
        return;
    }
    char cmd[600], line[512];
    snprintf(cmd, sizeof cmd, "vdb_print -l '%s' 2>&1", path);
    FILE *p = popen(cmd, "r");
    CHECK(p != NULL, "cannot run vdb_print");
    if (!p) return;
    int level_set = 0;
    long long active = -1;
    while (fgets(line, sizeof line, p)) {
        const char *s = line + strspn(line, " ");
        if (strncmp(s, "class: level set", 16) == 0) level_set = 1;
        if (strncmp(s, "Number of active voxels:", 24) == 0) {
            active = 0;
            for (s += 24; *s; s++)
                if (*s >= '0' && *s <= '9') active = active * 10 + (*s - '0');
        }
    }
    int rc = pclose(p);
    CHECK(rc == 0, "vdb_print exit status %d", rc);
    CHECK(level_set, "vdb_print does not report class level set");
    CHECK(active == (long long)n, "vdb_print reports %lld active voxels, expected %zu", active, n);
}

/* vdb_tool must load our output as-is and mesh it. */
static void test_vdb_tool_mesh(const char *path)
{
    if (!has_tool("vdb_tool")) {
        printf("skip: vdb_tool not installed (meshing our output)\n");
        return;
    }
    path_buf ply;
    in_dir(ply, "mesh.ply");
    CHECK(run_quiet("vdb_tool -read '%s' -ls2mesh -write '%s'", path, ply), "vdb_tool -ls2mesh");
    struct stat st;
    CHECK(stat(ply, &st) == 0 && st.st_size > 1000, "vdb_tool wrote no mesh");
    remove(ply);
}

static void expect_read_error(const char *path, const char *grid, const char *needle)
{
    sv_levelset r;
    int rc = sv_vdb_read(path, grid, &r);
    CHECK(rc == -1, "read of %s succeeded", path);
    CHECK(strstr(sv_last_error(), needle) != NULL, "error \"%s\" lacks \"%s\"", sv_last_error(),
          needle);
    CHECK(strchr(sv_last_error(), '\n') == NULL, "error is not one line");
    CHECK(r.ijk == NULL && r.value == NULL && r.n == 0, "failed read left data");
}

static void test_rejections(const char *good)
{
    path_buf missing, text, fog, vec;
    expect_read_error(in_dir(missing, "missing.vdb"), NULL, "No such file");
    expect_read_error(good, "nope", "no float grid named \"nope\"");

    in_dir(text, "text.vdb");
    FILE *f = fopen(text, "w");
    if (f) {
        fputs("this is not a vdb file\n", f);
        fclose(f);
    }
    expect_read_error(text, NULL, "not a VDB file");
    sv_vdb_grid_info info[1];
    CHECK(sv_vdb_list(text, info, 1) == -1, "list of a text file succeeded");
    remove(text);

    if (has_tool("vdb_tool")) {
        in_dir(fog, "fog.vdb");
        in_dir(vec, "vec.vdb");
        CHECK(run_quiet("vdb_tool -sphere r=1 dim=32 -ls2fog -write '%s'", fog),
              "vdb_tool -ls2fog");
        expect_read_error(fog, NULL, "is a fog volume, not a level set");
        CHECK(sv_vdb_list(fog, info, 1) == 1 && strcmp(info[0].grid_class, "fog volume") == 0,
              "list of fog: %s", sv_last_error());
        CHECK(run_quiet("vdb_tool -sphere r=1 dim=16 -grad keep=0 -write '%s'", vec),
              "vdb_tool -grad");
        expect_read_error(vec, NULL, "no float grid");
        CHECK(sv_vdb_list(vec, info, 1) == 1 && strcmp(info[0].value_type, "vec3s") == 0,
              "list of vec3s grid: %s %s", info[0].value_type, sv_last_error());
        remove(fog);
        remove(vec);
    } else {
        printf("skip: vdb_tool not installed (fog volume and vector grid cases)\n");
    }
}

static void test_write_failures(sv_levelset *ls)
{
    path_buf nodir, no, blocked, inner, out;
    in_dir(nodir, "no/such/dir/out.vdb");
    CHECK(sv_vdb_write(nodir, ls) == -1, "write into a missing folder succeeded");
    CHECK(strstr(sv_last_error(), nodir) != NULL, "error \"%s\" lacks the path", sv_last_error());
    CHECK(!file_exists(in_dir(no, "no")), "missing folder got created");

    /* The rename fails when the target is a non-empty folder: the temporary must go. */
    in_dir(blocked, "blocked.vdb");
    in_dir(inner, "blocked.vdb/keep");
    mkdir(blocked, 0755);
    FILE *f = fopen(inner, "w");
    if (f) fclose(f);
    CHECK(sv_vdb_write(blocked, ls) == -1, "write onto a folder succeeded");
    CHECK(count_tmp_files(dir) == 0, "temporary file left after a failed rename");
    remove(inner);
    rmdir(blocked);

    in_dir(out, "bad.vdb");
    int32_t second[3];
    memcpy(second, ls->ijk + 3, sizeof second);
    memcpy(ls->ijk + 3, ls->ijk, sizeof second);
    CHECK(sv_vdb_write(out, ls) == -1 && strstr(sv_last_error(), "distinct"),
          "duplicate voxels accepted: %s", sv_last_error());
    memcpy(ls->ijk + 3, second, sizeof second);
    ls->xform[5] *= 2;
    CHECK(sv_vdb_write(out, ls) == -1, "non-uniform scale accepted");
    ls->xform[5] /= 2;
    CHECK(count_tmp_files(dir) == 0 && !file_exists(out), "failed writes left files");
}

int main(void)
{
    const char *tmp = getenv("TMPDIR");
    snprintf(dir, sizeof dir, "%s/sirvdb-test-vdb-XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(dir)) {
        printf("cannot create a temporary folder\n");
        return 1;
    }
    sv_levelset ls;
    sphere_levelset(&ls);
    path_buf path;
    in_dir(path, "sphere.vdb");

    test_round_trip(&ls, path);
    test_vdb_print(path, ls.n);
    test_vdb_tool_mesh(path);
    test_rejections(path);
    test_write_failures(&ls);

    remove(path);
    rmdir(dir);
    printf("sphere band of %zu voxels\n", ls.n);
    sv_levelset_free(&ls);
    return check_result("test_vdb");
}
