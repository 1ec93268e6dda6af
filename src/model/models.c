#include "models.h"

#include <stdio.h>
#include <string.h>

#include "embedded.h"
#include "entropy_model.h"
#include "error.h"

#ifndef SIRVDB_DEFAULT_MODEL
#define SIRVDB_DEFAULT_MODEL "vr2"
#endif

const char *sv_model_default_name(void) { return SIRVDB_DEFAULT_MODEL; }

static const sv_embedded *shipped(const char *name)
{
    for (const sv_embedded *e = sv_models_embedded; e->name; e++)
        if (!strcmp(e->name, name)) return e;
    return NULL;
}

/* The name a request resolves to among the shipped models (NULL: not shipped). */
static const char *resolve(const char *name)
{
    if (!name || !strcmp(name, "default")) name = SIRVDB_DEFAULT_MODEL;
    return shipped(name) ? name : NULL;
}

int sv_model_is_placeholder(const char *name)
{
    return (!name || !strcmp(name, "default") || !strcmp(name, SV_MODEL_PLACEHOLDER)) && !resolve(name);
}

void sv_model_list(char *buf, size_t n)
{
    size_t at = 0;
    buf[0] = 0;
    for (const sv_embedded *e = sv_models_embedded; e->name && at < n; e++) {
        int w = snprintf(buf + at, n - at, "%s%s", at ? ", " : "", e->name);
        if (w < 0) break;
        at += (size_t)w;
    }
    if (!buf[0]) snprintf(buf, n, "none yet");
}

/* The id must name the bytes a decoder would load: recompute it after exporting. */
static int with_tables(sv_snc_model *m)
{
    if (m->ncdf > 0) return 0;
    if (sv_entropy_export(m)) return -1;
    return sv_snc_model_refresh_id(m);
}

int sv_model_open(const char *name, sv_snc_model *m)
{
    memset(m, 0, sizeof *m);
    const char *ship = resolve(name);
    if (ship) {
        const sv_embedded *e = shipped(ship);
        char what[96];
        snprintf(what, sizeof what, "shipped model %s", ship);
        if (sv_snc_model_parse_known(e->data, e->size, what, e->sha256, m)) return -1;
    } else if (sv_model_is_placeholder(name)) {
        sv_snc_arch arch = sv_snc_default_arch();
        if (sv_snc_model_init(m, &arch, 1)) return -1;
    } else if (!strchr(name, '/') && !strchr(name, '.')) {
        char list[256];
        sv_model_list(list, sizeof list);
        return sv_fail("no shipped model named '%s' (shipped: %s); a model file needs its path", name, list);
    } else if (sv_snc_model_load(name, m)) {
        return -1;
    }
    if (with_tables(m)) {
        sv_snc_model_free(m);
        return -1;
    }
    return 0;
}

int sv_model_open_for(const char *name, const uint8_t *id, size_t id_len, sv_snc_model *m)
{
    if (!name)
        for (const sv_embedded *e = sv_models_embedded; e->name; e++) {
            /* a shipped file has its tables, so its id is its bytes' hash */
            if (!memcmp(e->sha256, id, id_len)) return sv_model_open(e->name, m);
        }
    return sv_model_open(name, m);
}
