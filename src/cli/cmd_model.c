/* sirvdb model: create (and later export) SNC model files (.snc, src/model/FORMAT_snc.md). */
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "error.h"
#include "snc_model.h"

static const char model_help[] =
    "usage: sirvdb model --init [--seed S] OUT.snc\n"
    "\n"
    "Writes an SNC model file (.snc) holding a randomly initialised network of the\n"
    "default architecture (width 16, 5 Res units per Block, 2 stages): normal weights\n"
    "scaled to keep activations at unit scale (He before ReLUs, residual branches damped),\n"
    "quantised to int8 per tensor, zero biases, and the factorized entropy model at its\n"
    "initial values (Balle et al. 2018, init scale 8). Prints the parameter count and the\n"
    "model id (SHA-256 of the file's bytes).\n"
    "\n"
    "options:\n"
    "  --init     write a random model (the only action for now)\n"
    "  --seed S   random seed (default 1); a seed always gives the same file\n";

static size_t param_count(const sv_snc_model *m)
{
    size_t n = (size_t)m->arch.width * SV_ENTROPY_PARAMS;
    for (size_t i = 0; i < m->nlayers; i++)
        n += sv_layer_weights(&m->layers[i].desc) + (size_t)m->layers[i].desc.cout;
    return n;
}

int cmd_model(int argc, char **argv)
{
    const char *cmd = "model";
    const char *out[1] = {NULL};
    int nout = 0, init = 0;
    uint64_t seed = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        long v;
        if (cli_is_help(a)) {
            fputs(model_help, stdout);
            return 0;
        } else if (strcmp(a, "--init") == 0) {
            init = 1;
        } else if (strcmp(a, "--seed") == 0) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 0, LONG_MAX, &v)) return 2;
            seed = (uint64_t)v;
        } else if (cli_positional(cmd, a, out, &nout, 1)) {
            return 2;
        }
    }
    if (!init) return cli_usage_error(cmd, "needs an action: --init");
    if (nout < 1) return cli_usage_error(cmd, "needs an output file OUT.snc");
    sv_snc_arch arch = sv_snc_default_arch();
    sv_snc_model m;
    if (sv_snc_model_init(&m, &arch, seed)) return cli_report(cmd);
    if (sv_snc_model_save(&m, out[0])) {
        sv_snc_model_free(&m);
        return cli_report(cmd);
    }
    char hex[65];
    for (int k = 0; k < 32; k++) snprintf(hex + 2 * k, 3, "%02x", m.id[k]);
    printf("%s: SNC model, %zu parameters, seed %llu, id %s\n", out[0], param_count(&m),
           (unsigned long long)seed, hex);
    sv_snc_model_free(&m);
    return 0;
}
