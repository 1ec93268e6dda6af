// The OpenMesh shim: the only file that includes OpenMesh. Reads STL through OpenMesh
// (which merges its repeated corners into shared vertices) into the plain C sv_mesh; PLY,
// OFF and OBJ go through our own hostile-input readers (ply_read.c, text_read.c): OpenMesh
// 9.0's PLY reader crashes on corrupted headers, its OFF reader misreads face colours and
// trusts counts, its OBJ reader opens whatever file an mtllib line names (text_read.h).
// What its STL reader would trust or misread is checked first (mesh_sniff.h, text_read.h).
#include "mesh_io.h"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>

#include "c_locale.h"
#include "error.h"
#include "mesh_sniff.h"
#include "text_read.h"
#include "ply_read.h"
#include "path_util.h"

namespace {
struct Traits : OpenMesh::DefaultTraits {
    // Geometry only: no normals, colours or texture coordinates.
    VertexAttributes(OpenMesh::Attributes::None);
    FaceAttributes(OpenMesh::Attributes::None);
    HalfedgeAttributes(OpenMesh::Attributes::None);
    EdgeAttributes(OpenMesh::Attributes::None);
};
typedef OpenMesh::TriMesh_ArrayKernelT<Traits> TriMesh;

// OpenMesh reports problems on std::cerr and std::cout; keep them out of our output.
struct QuietStreams {
    std::ostringstream sink; // declared first: constructed before the others take its buffer
    std::streambuf *old_err, *old_out;
    QuietStreams() : old_err(std::cerr.rdbuf(sink.rdbuf())), old_out(std::cout.rdbuf(sink.rdbuf())) {}
    ~QuietStreams()
    {
        std::cerr.rdbuf(old_err);
        std::cout.rdbuf(old_out);
    }
};
} // namespace

extern "C" int sv_mesh_readable_ext(const char *path)
{
    return sv_path_has_ext(path, ".obj") || sv_path_has_ext(path, ".ply") ||
           sv_path_has_ext(path, ".off") || sv_path_has_ext(path, ".stl");
}

static int read_mesh(const char *path, sv_mesh *out)
{
    std::memset(out, 0, sizeof *out);
    if (!sv_mesh_readable_ext(path))
        return sv_fail("%s: unknown mesh format (expected .obj, .ply, .off or .stl)", path);
    unsigned char *buf = nullptr;
    size_t n = 0;
    if (sv_read_file(path, (size_t)1 << 34, "a mesh", &buf, &n)) return -1;
    size_t head = n < SV_SNIFF_BYTES ? n : SV_SNIFF_BYTES;
    int stl = sv_path_has_ext(path, ".stl");
    /* PLY, OFF, OBJ: ours (see the top of this file); STL: what OpenMesh would trust (a
     * binary count) or misread (an ASCII "nan") is checked before it reads the file */
    int rc = n == 0                          ? sv_fail("%s: the file is empty", path)
             : sv_path_has_ext(path, ".ply") ? sv_ply_parse(path, buf, n, out)
             : sv_path_has_ext(path, ".off") ? sv_off_parse(path, buf, n, out)
             : !stl                          ? sv_obj_parse(path, buf, n, out)
             : sv_stl_sniff(path, buf, head, (long long)n) ? -1
             : sv_stl_is_ascii(buf, head, (long long)n)    ? sv_stl_ascii_check(path, buf, n)
                                                           : 0;
    std::free(buf);
    if (rc || !stl) return rc;
    TriMesh mesh;
    bool ok;
    try {
        QuietStreams quiet;
        OpenMesh::IO::Options opt;
        ok = OpenMesh::IO::read_mesh(mesh, path, opt);
    } catch (const std::exception &e) {
        return sv_fail("%s: cannot read mesh: %s", path, e.what());
    }
    if (!ok) return sv_fail("%s: cannot read mesh (malformed file?)", path);

    if (sv_mesh_alloc(out, mesh.n_vertices(), mesh.n_faces())) return -1;
    for (auto v : mesh.vertices()) {
        const auto &p = mesh.point(v);
        for (int k = 0; k < 3; k++) out->verts[3 * (size_t)v.idx() + k] = p[k];
    }
    size_t nf = 0;
    for (auto fh : mesh.faces()) {
        int k = 0;
        for (auto v : mesh.fv_range(fh)) {
            if (k < 3) out->faces[3 * nf + k] = (uint32_t)v.idx();
            k++;
        }
        if (k == 3) nf++;
    }
    out->nfaces = nf;
    return 0;
}

extern "C" int sv_mesh_read(const char *path, sv_mesh *out)
{
    sv_c_locale l; // every reader's numbers are C-locale text (c_locale.h)
    sv_c_locale_enter(&l);
    int rc = read_mesh(path, out);
    sv_c_locale_leave(&l);
    return rc;
}
