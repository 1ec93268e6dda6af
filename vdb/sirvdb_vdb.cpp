// OpenVDB behind the C API of sirvdb_vdb.h: float level sets in and out as plain arrays.
#include "sirvdb_vdb.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/LevelSetRebuild.h>
#include <openvdb/tools/LevelSetTracker.h>
#include <openvdb/tools/SignedFloodFill.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>
#include <sys/stat.h>
#include <unistd.h>

#include "error.h"
#include "path_util.h"

namespace {

const char *const KEY_CENTER = "sirvdb_center";
const char *const KEY_SCALE = "sirvdb_scale";
const char *const KEY_RES = "sirvdb_res";
const char *const KEY_BAND = "sirvdb_band";
const char *const KEY_VERSION = "sirvdb_version";

void init_openvdb()
{
    static const bool done = (openvdb::initialize(), true);
    (void)done;
}

// Exception texts may hold newlines; the CLI prints errors as one line.
int fail_exception(const char *path, const char *what)
{
    std::string s = what;
    for (char &c : s)
        if (c == '\n' || c == '\r') c = ' ';
    return sv_fail("%s: %s", path, s.c_str());
}

void copy_name(char *dst, size_t n, const std::string &src)
{
    snprintf(dst, n, "%s", src.c_str());
}

// io::File::write never checks its ofstream, so a full disk would commit a truncated
// file; writing the same seekable archive into our own stream lets us check it.
struct CheckedArchive : openvdb::io::Archive {
    bool write_file(const char *path, const openvdb::GridCPtrVec &grids) const
    {
        std::ofstream os(path, std::ios_base::out | std::ios_base::binary | std::ios_base::trunc);
        if (!os) return false;
        Archive::write(os, grids, /*seekable=*/true);
        os.close();
        return !os.fail();
    }
};

int check_xform(const char *path, const sv_levelset *ls)
{
    const double *m = ls->xform, s = m[0];
    if (m[1] != 0 || m[2] != 0 || m[4] != 0 || m[6] != 0 || m[8] != 0 || m[9] != 0 ||
        m[5] != s || m[10] != s || !(s > 0) || !std::isfinite(s))
        return sv_fail("%s: transform must be a positive uniform scale plus a translation", path);
    if (!std::isfinite(m[3]) || !std::isfinite(m[7]) || !std::isfinite(m[11]))
        return sv_fail("%s: transform translation is not finite", path);
    if (!(std::fabs(ls->voxel_size - s) <= 1e-9 * s))
        return sv_fail("%s: voxel size %g does not match the transform scale %g", path,
                       ls->voxel_size, s);
    /* OpenVDB's scale maps refuse a determinant under 3 x its double tolerance */
    const double smallest = std::cbrt(3.0 * openvdb::math::Tolerance<double>::value());
    if (s < smallest)
        return sv_fail("%s: voxel size %g is below the smallest OpenVDB can store (%.3g): scale the input up or "
                       "use a lower --res", path, s, smallest);
    return 0;
}

/* levelSetRebuild meshes the band and fills that mesh's inside, which also closes the
 * small holes of a decoded band (a dropped voxel); but a hole it cannot close lets the
 * fill leak and the rebuilt grid loses most of its surface (homer at K = 64: 402 vertices
 * of 5,000). Whether the rebuild kept the sign of the band's voxels that are clearly off
 * the surface (all but 1 in 1,000). */
static bool rebuild_agrees(const openvdb::FloatGrid &band, const openvdb::FloatGrid &re, double voxel)
{
    openvdb::FloatGrid::ConstAccessor acc = re.getConstAccessor();
    size_t n = 0, flipped = 0;
    for (openvdb::FloatGrid::ValueOnCIter it = band.cbeginValueOn(); it; ++it) {
        const float v = *it;
        if (std::fabs(v) < 0.5 * voxel) continue;
        n++;
        flipped += (acc.getValue(it.getCoord()) < 0.0f) != (v < 0.0f);
    }
    return flipped * 1000 <= n;
}

/* The fallback: the band widened outwards in place (LevelSetTracker: dilation, then the
 * Eikonal equation's renormalisation), every new distance from its neighbours. */
static void widen_band(openvdb::FloatGrid &grid, double half_width, double voxel)
{
    openvdb::tools::LevelSetTracker<openvdb::FloatGrid> tracker(grid);
    tracker.setSpatialScheme(openvdb::math::FIRST_BIAS);
    tracker.setTemporalScheme(openvdb::math::TVD_RK1);
    tracker.resize(unsigned(std::ceil(half_width)));
    const float bg = float(half_width * voxel);
    for (openvdb::FloatGrid::ValueOnIter it = grid.beginValueOn(); it; ++it) it.setValue(std::clamp(*it, -bg, bg));
    openvdb::tools::changeLevelSetBackground(grid.tree(), bg);
}

openvdb::FloatGrid::Ptr build_grid(const char *path, const sv_levelset *ls)
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(float(ls->background));
    openvdb::math::Transform::Ptr xf =
        openvdb::math::Transform::createLinearTransform(ls->xform[0]);
    xf->postTranslate(openvdb::Vec3d(ls->xform[3], ls->xform[7], ls->xform[11]));
    grid->setTransform(xf);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setSaveFloatAsHalf(false);
    const size_t nl = strnlen(ls->name, sizeof ls->name);
    grid->setName(nl ? std::string(ls->name, nl) : std::string("surface"));

    openvdb::FloatGrid::Accessor acc = grid->getAccessor();
    for (size_t i = 0; i < ls->n; i++) {
        const int32_t *p = ls->ijk + 3 * i;
        acc.setValueOn(openvdb::Coord(p[0], p[1], p[2]), ls->value[i]);
    }
    if (grid->activeVoxelCount() != ls->n) {
        sv_fail("%s: %zu voxels given but only %llu distinct coordinates", path, ls->n,
                (unsigned long long)grid->activeVoxelCount());
        return nullptr;
    }
    // Readers test inside/outside on inactive values, so the interior must be negative.
    openvdb::tools::signedFloodFill(grid->tree());
    if (ls->half_width > 0) { /* a standard band, as OpenVDB's and Houdini's tools expect */
        openvdb::FloatGrid::Ptr re = openvdb::tools::levelSetRebuild(*grid, 0.0f, float(ls->half_width));
        if (rebuild_agrees(*grid, *re, ls->voxel_size)) {
            re->setTransform(grid->transform().copy());
            re->setGridClass(openvdb::GRID_LEVEL_SET);
            re->setSaveFloatAsHalf(false);
            re->setName(grid->getName());
            grid = re;
        } else {
            widen_band(*grid, ls->half_width, ls->voxel_size);
        }
    }

    if (ls->has_meta) {
        const openvdb::Vec3d center(ls->center[0], ls->center[1], ls->center[2]);
        const std::string version(ls->version, strnlen(ls->version, sizeof ls->version));
        grid->insertMeta(KEY_CENTER, openvdb::Vec3DMetadata(center));
        grid->insertMeta(KEY_SCALE, openvdb::DoubleMetadata(ls->scale));
        grid->insertMeta(KEY_RES, openvdb::Int32Metadata(ls->res));
        grid->insertMeta(KEY_BAND, openvdb::DoubleMetadata(ls->band));
        grid->insertMeta(KEY_VERSION, openvdb::StringMetadata(version));
    }
    return grid;
}

int open_file(const char *path, openvdb::io::File &file)
{
    struct stat st;
    if (stat(path, &st) != 0) return sv_fail("%s: cannot open: %s", path, strerror(errno));
    if (!S_ISREG(st.st_mode)) return sv_fail("%s: not a regular file", path);
    file.open(/*delayLoad=*/false);
    return 0;
}

const char *class_article(openvdb::GridClass c)
{
    switch (c) {
    case openvdb::GRID_FOG_VOLUME: return "a fog volume";
    case openvdb::GRID_STAGGERED: return "a staggered grid";
    default: return "of unknown class with a non-positive background";
    }
}

// Loads the first float grid (by OpenVDB's grid order: sorted by name) or the one named
// grid_name, and checks that it is a level set we can represent: affine transform and
// no active tiles (a narrow band is voxels only; voxelizing a tile could be huge).
int load_level_set(const char *path, const char *grid_name, openvdb::FloatGrid::Ptr &out)
{
    init_openvdb();
    try {
        openvdb::io::File file(path);
        if (open_file(path, file)) return -1;
        std::string unique;
        for (auto it = file.beginName(); it != file.endName(); ++it) {
            openvdb::GridBase::Ptr meta = file.readGridMetadata(it.gridName());
            if (!meta->isType<openvdb::FloatGrid>()) continue;
            if (grid_name && meta->getName() != grid_name) continue;
            unique = it.gridName();
            break;
        }
        if (unique.empty()) {
            if (grid_name) return sv_fail("%s: no float grid named \"%s\"", path, grid_name);
            return sv_fail("%s: no float grid", path);
        }
        openvdb::FloatGrid::Ptr grid =
            openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(unique));
        file.close();

        const std::string gname = grid->getName();
        const char *name = gname.c_str();
        const openvdb::GridClass cls = grid->getGridClass();
        if (cls != openvdb::GRID_LEVEL_SET &&
            !(cls == openvdb::GRID_UNKNOWN && grid->background() > 0))
            return sv_fail("%s: grid %s is %s, not a level set", path, name, class_article(cls));
        if (!grid->transform().isLinear())
            return sv_fail("%s: grid %s has a non-affine (frustum) transform", path, name);
        const openvdb::Index64 tiles = grid->tree().activeTileCount();
        if (tiles)
            return sv_fail("%s: grid %s has %llu active tiles; a level set has active voxels only",
                           path, name, (unsigned long long)tiles);
        out = grid;
        return 0;
    } catch (const std::exception &e) {
        return fail_exception(path, e.what());
    }
}

template <typename V>
V meta_value(const openvdb::GridBase &g, const char *key, bool &found)
{
    const typename openvdb::TypedMetadata<V>::ConstPtr m =
        g.getMetadata<openvdb::TypedMetadata<V>>(key);
    if (!m) {
        found = false;
        return V();
    }
    return m->value();
}

void read_meta(const openvdb::GridBase &g, sv_levelset *ls)
{
    bool all = true;
    const openvdb::Vec3d c = meta_value<openvdb::Vec3d>(g, KEY_CENTER, all);
    const double scale = meta_value<double>(g, KEY_SCALE, all);
    const int32_t res = meta_value<int32_t>(g, KEY_RES, all);
    const double band = meta_value<double>(g, KEY_BAND, all);
    const std::string version = meta_value<std::string>(g, KEY_VERSION, all);
    if (!all) return;
    ls->has_meta = 1;
    for (int i = 0; i < 3; i++) ls->center[i] = c[i];
    ls->scale = scale;
    ls->res = res;
    ls->band = band;
    copy_name(ls->version, sizeof ls->version, version);
}

// Our keys present on g as "key=value ..." (each key independently, for `sirvdb info`).
std::string meta_string(const openvdb::GridBase &g)
{
    char buf[160];
    std::string s;
    auto add = [&s, &buf]() {
        if (!s.empty()) s += ' ';
        s += buf;
    };
    if (auto m = g.getMetadata<openvdb::Int32Metadata>(KEY_RES)) {
        snprintf(buf, sizeof buf, "%s=%d", KEY_RES, m->value());
        add();
    }
    if (auto m = g.getMetadata<openvdb::DoubleMetadata>(KEY_BAND)) {
        snprintf(buf, sizeof buf, "%s=%.9g", KEY_BAND, m->value());
        add();
    }
    if (auto m = g.getMetadata<openvdb::DoubleMetadata>(KEY_SCALE)) {
        snprintf(buf, sizeof buf, "%s=%.9g", KEY_SCALE, m->value());
        add();
    }
    if (auto m = g.getMetadata<openvdb::Vec3DMetadata>(KEY_CENTER)) {
        const openvdb::Vec3d &c = m->value();
        snprintf(buf, sizeof buf, "%s=%.9g,%.9g,%.9g", KEY_CENTER, c[0], c[1], c[2]);
        add();
    }
    if (auto m = g.getMetadata<openvdb::StringMetadata>(KEY_VERSION)) {
        snprintf(buf, sizeof buf, "%s=%.60s", KEY_VERSION, m->value().c_str());
        add();
    }
    return s;
}

} // namespace

int sv_vdb_write(const char *path, const sv_levelset *ls)
{
    if (ls->n && (!ls->ijk || !ls->value)) return sv_fail("%s: level set has no arrays", path);
    if (!(ls->background > 0) || !std::isfinite(ls->background))
        return sv_fail("%s: level set background must be positive", path);
    for (size_t i = 0; i < ls->n; i++)
        if (!std::isfinite(ls->value[i]))
            return sv_fail("%s: voxel %zu has a non-finite value", path, i);
    if (check_xform(path, ls)) return -1;

    char tmp[4096];
    int fd = sv_tmp_create(path, tmp, sizeof tmp);
    if (fd < 0) return -1;
    close(fd); /* OpenVDB opens it by name: ours, created exclusively, truncated in place */
    init_openvdb();
    try {
        openvdb::FloatGrid::Ptr grid = build_grid(path, ls);
        if (!grid) return -1;
        openvdb::GridCPtrVec grids{grid};
        errno = 0;
        if (!CheckedArchive().write_file(tmp, grids)) {
            const int e = errno;
            remove(tmp);
            return sv_fail("%s: cannot write: %s", path, e ? strerror(e) : "I/O error");
        }
    } catch (const std::exception &e) {
        remove(tmp);
        return fail_exception(path, e.what());
    }
    return sv_commit_tmp(tmp, path);
}

int sv_vdb_read_direct(const char *path, const char *grid_name, sv_levelset *ls)
{
    memset(ls, 0, sizeof *ls);
    openvdb::FloatGrid::Ptr grid;
    if (load_level_set(path, grid_name, grid)) return -1;
    sv_levelset r;
    memset(&r, 0, sizeof r);
    try {
        const openvdb::FloatTree &tree = grid->tree();
        const size_t n = size_t(tree.activeVoxelCount());
        if (n > SIZE_MAX / (3 * sizeof(int32_t)))
            return sv_fail("%s: %zu active voxels do not fit in memory", path, n);
        if (n) {
            r.ijk = static_cast<int32_t *>(malloc(3 * n * sizeof(int32_t)));
            r.value = static_cast<float *>(malloc(n * sizeof(float)));
            if (!r.ijk || !r.value) {
                sv_levelset_free(&r);
                return sv_fail("%s: out of memory for %zu voxels", path, n);
            }
        }
        // Emit voxels sorted by (i, j, k): sort the leaves (8^3 blocks) by origin, then
        // for each x slab of leaves walk i, each y column j, and the column's leaves in z.
        typedef openvdb::FloatTree::LeafNodeType Leaf;
        std::vector<const Leaf *> leaves;
        leaves.reserve(tree.leafCount());
        for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
        std::sort(leaves.begin(), leaves.end(),
                  [](const Leaf *a, const Leaf *b) { return a->origin() < b->origin(); });
        for (size_t xs = 0; xs < leaves.size();) {
            size_t xe = xs;
            while (xe < leaves.size() && leaves[xe]->origin().x() == leaves[xs]->origin().x()) xe++;
            for (int i = 0; i < 8; i++)
                for (size_t ys = xs; ys < xe;) {
                    size_t ye = ys;
                    while (ye < xe && leaves[ye]->origin().y() == leaves[ys]->origin().y()) ye++;
                    for (int j = 0; j < 8; j++)
                        for (size_t l = ys; l < ye; l++) {
                            const Leaf *leaf = leaves[l];
                            const openvdb::Coord o = leaf->origin();
                            for (int k = 0; k < 8; k++) {
                                const openvdb::Index off = openvdb::Index(i << 6 | j << 3 | k);
                                if (!leaf->isValueOn(off)) continue;
                                r.ijk[3 * r.n] = o.x() + i;
                                r.ijk[3 * r.n + 1] = o.y() + j;
                                r.ijk[3 * r.n + 2] = o.z() + k;
                                r.value[r.n++] = leaf->getValue(off);
                            }
                        }
                    ys = ye;
                }
            xs = xe;
        }

        // OpenVDB maps row vectors (w = [ijk 1] * M); ours is the transposed 3x4.
        const openvdb::Mat4d m = grid->transform().baseMap()->getAffineMap()->getMat4();
        for (int row = 0; row < 3; row++)
            for (int col = 0; col < 4; col++) r.xform[4 * row + col] = m(col, row);
        r.voxel_size = grid->transform().voxelSize()[0];
        r.background = grid->background();
        copy_name(r.name, sizeof r.name, grid->getName());
        read_meta(*grid, &r);
    } catch (const std::exception &e) {
        sv_levelset_free(&r);
        return fail_exception(path, e.what());
    }
    *ls = r;
    return 0;
}

int sv_vdb_sample_value(const char *path, const int32_t ijk[3], float *out)
{
    openvdb::FloatGrid::Ptr grid;
    if (load_level_set(path, nullptr, grid)) return -1;
    *out = grid->tree().getValue(openvdb::Coord(ijk[0], ijk[1], ijk[2]));
    return 0;
}

int sv_vdb_list_direct(const char *path, sv_vdb_grid_info *info, int max)
{
    init_openvdb();
    try {
        openvdb::io::File file(path);
        if (open_file(path, file)) return -1;
        int count = 0;
        for (auto it = file.beginName(); it != file.endName() && count < max; ++it, ++count) {
            // Full read: the active voxel count needs the topology.
            const openvdb::GridBase::Ptr g = file.readGrid(it.gridName());
            sv_vdb_grid_info *d = info + count;
            memset(d, 0, sizeof *d);
            copy_name(d->name, sizeof d->name, g->getName());
            copy_name(d->grid_class, sizeof d->grid_class,
                      openvdb::GridBase::gridClassToString(g->getGridClass()));
            copy_name(d->value_type, sizeof d->value_type, g->valueType());
            const openvdb::Vec3d vs = g->transform().voxelSize();
            for (int i = 0; i < 3; i++) d->voxel_size[i] = vs[i];
            d->active_voxels = g->activeVoxelCount();
            if (auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g)) {
                d->background = fg->background();
                if (vs[0] > 0) d->band_voxels = d->background / vs[0];
            }
            copy_name(d->meta, sizeof d->meta, meta_string(*g));
        }
        file.close();
        return count;
    } catch (const std::exception &e) {
        return fail_exception(path, e.what());
    }
}

void sv_levelset_free(sv_levelset *ls)
{
    free(ls->ijk);
    free(ls->value);
    memset(ls, 0, sizeof *ls);
}
