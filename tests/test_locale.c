/* The mesh readers and writers in a comma-decimal locale, as a host program that links
 * the library may set one (setlocale(LC_ALL, "")): "0.5" must still read as 0.5, an OBJ
 * must still be written with points, and the host's locale must be left as it was.
 * ctest runs this with LOCPATH naming a de_DE.UTF-8 made by localedef (tests/CMakeLists.txt). */
#include <locale.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "error.h"
#include "mesh_io.h"

/* The same tetrahedron in each text format, with coordinates a comma locale misreads
 * (strtod stops at the point: 0.5 -> 0) and that are exact in binary. */
static const float want[4][3] = {{0.5f, 1.25f, -2.75f}, {3.5f, 0.125f, 0.0f}, {-1.5f, 2.0f, 0.25f}, {0.0f, -0.5f, 1.75f}};
static const char *const files[][2] = {
    {"t.obj", "v 0.5 1.25 -2.75\nv 3.5 0.125 0\nv -1.5 2.0 0.25\nv 0 -0.5 1.75\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"},
    {"t.off", "OFF\n4 4 0\n0.5 1.25 -2.75\n3.5 0.125 0\n-1.5 2.0 0.25\n0 -0.5 1.75\n"
              "3 0 1 2\n3 0 2 3\n3 0 3 1\n3 1 3 2\n"},
    {"t.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
              "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
              "0.5 1.25 -2.75\n3.5 0.125 0\n-1.5 2.0 0.25\n0 -0.5 1.75\n3 0 1 2\n3 0 2 3\n3 0 3 1\n3 1 3 2\n"},
    {"t.stl", "solid t\n"
              "facet normal 0 0 0\nouter loop\nvertex 0.5 1.25 -2.75\nvertex 3.5 0.125 0\nvertex -1.5 2.0 0.25\nendloop\nendfacet\n"
              "facet normal 0 0 0\nouter loop\nvertex 0.5 1.25 -2.75\nvertex -1.5 2.0 0.25\nvertex 0 -0.5 1.75\nendloop\nendfacet\n"
              "facet normal 0 0 0\nouter loop\nvertex 0.5 1.25 -2.75\nvertex 0 -0.5 1.75\nvertex 3.5 0.125 0\nendloop\nendfacet\n"
              "facet normal 0 0 0\nouter loop\nvertex 3.5 0.125 0\nvertex 0 -0.5 1.75\nvertex -1.5 2.0 0.25\nendloop\nendfacet\n"
              "endsolid t\n"},
};

/* 1 if every corner of m is one of the tetrahedron's four points and each of them is used. */
static int is_tetrahedron(const sv_mesh *m)
{
    if (m->nfaces != 4) return 0;
    int seen[4] = {0};
    for (size_t i = 0; i < 3 * m->nfaces; i++) {
        const float *p = m->verts + 3 * (size_t)m->faces[i];
        int hit = -1;
        for (int k = 0; k < 4; k++)
            if (!memcmp(p, want[k], sizeof want[k])) hit = k;
        if (hit < 0) return 0;
        seen[hit] = 1;
    }
    return seen[0] && seen[1] && seen[2] && seen[3];
}

static int comma_locale(void) { return strcmp(localeconv()->decimal_point, ",") == 0; }

int main(int argc, char **argv)
{
    const char *example = argc > 1 ? argv[1] : "examples/homer.ply";
    CHECK(setlocale(LC_ALL, "de_DE.UTF-8") != NULL && comma_locale(),
          "no de_DE.UTF-8 locale with a decimal comma (LOCPATH=%s; localedef needs the locales package)",
          getenv("LOCPATH") ? getenv("LOCPATH") : "unset");
    char dir[] = "/tmp/sirvdb-locale-XXXXXX", path[600];
    CHECK(mkdtemp(dir) != NULL, "mkdtemp");
    for (size_t k = 0; k < sizeof files / sizeof files[0]; k++) {
        snprintf(path, sizeof path, "%s/%s", dir, files[k][0]);
        FILE *f = fopen(path, "w");
        fputs(files[k][1], f);
        fclose(f);
        sv_mesh m;
        int rc = sv_mesh_read(path, &m);
        CHECK(rc == 0, "%s: %s", files[k][0], sv_last_error());
        if (!rc) CHECK(is_tetrahedron(&m), "%s read as other points (first %g %g %g)", files[k][0], m.verts[0],
                       m.verts[1], m.verts[2]);
        if (!rc) sv_mesh_free(&m);
        CHECK(comma_locale(), "reading %s changed the program's locale", files[k][0]);
        remove(path);
    }
    /* a real mesh written as OBJ and read back: points, not commas, and the same floats */
    sv_mesh m, back;
    CHECK(sv_mesh_read(example, &m) == 0, "%s", sv_last_error());
    snprintf(path, sizeof path, "%s/w.obj", dir);
    CHECK(sv_mesh_write(path, &m) == 0, "%s", sv_last_error());
    CHECK(comma_locale(), "writing an OBJ changed the program's locale");
    FILE *f = fopen(path, "r");
    char line[256] = "";
    while (f && fgets(line, sizeof line, f) && line[0] != 'v') continue;
    if (f) fclose(f);
    CHECK(line[0] == 'v' && !strchr(line, ','), "the OBJ's first vertex line is '%s'", line);
    CHECK(sv_mesh_read(path, &back) == 0, "%s", sv_last_error());
    CHECK(back.nverts == m.nverts && back.nfaces == m.nfaces &&
              !memcmp(back.verts, m.verts, 3 * m.nverts * sizeof *m.verts) &&
              !memcmp(back.faces, m.faces, 3 * m.nfaces * sizeof *m.faces),
          "%s did not read back as %s", path, example);
    sv_mesh_free(&m), sv_mesh_free(&back);
    remove(path);
    rmdir(dir);
    return check_result("test_locale");
}
