#include "models.h"

#include <string.h>

#include "entropy_model.h"
#include "error.h"

int sv_model_builtin_is_placeholder(void) { return 1; }

/* The id must name the bytes a decoder would load: recompute it from the saved form. */
static int with_tables(sv_snc_model *m)
{
    if (m->ncdf > 0) return 0;
    if (sv_entropy_export(m)) return -1;
    return sv_snc_model_refresh_id(m);
}

int sv_model_open(const char *name, sv_snc_model *m)
{
    memset(m, 0, sizeof *m);
    if (!name || !strcmp(name, "default") || !strcmp(name, SV_MODEL_BUILTIN)) {
        sv_snc_arch arch = sv_snc_default_arch();
        if (sv_snc_model_init(m, &arch, 1)) return -1;
    } else if (sv_snc_model_load(name, m)) {
        return -1;
    }
    if (with_tables(m)) {
        sv_snc_model_free(m);
        return -1;
    }
    return 0;
}
