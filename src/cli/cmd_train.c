/* sirvdb train: trains an SNC model on a folder of meshes (issue 5): random symmetric
 * crops of cached SIRs (train_data.h) through the trainer (snc_train.h), with
 * checkpoints, --resume, and validation through the real codec (codec.h, metrics.h). */
#include <inttypes.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/stat.h>
#include <time.h>

#include "cl_device.h"
#include "cli.h"
#include "codec.h"
#include "error.h"
#include "mesh_io.h"
#include "metrics.h"
#include "models.h"
#include "backend.h"
#include "path_util.h"
#include "snc_train.h"
#include "surface.h"
#include "train_data.h"
#include "train_mpi.h"

#define MAX_RES 16       /* entries of --res */
#define MAX_BATCH 256    /* crops per step */
#define RING 100         /* steps averaged for the final losses */
#define PRINT_S 10.0     /* seconds between progress lines */
#define WARMUP_STEPS 200 /* linear warm-up of the learning rate */
#define FINAL_LR 0.1     /* the cosine decay ends at this fraction of --lr */

static const char train_help[] =
    "usage: sirvdb train --lambda L[,HI] --out MODEL.snc [--rates N] [--data DIR] [--res K1,K2,...]\n"
    "                    [--steps N] [--lr LR] [--init MODEL] [--resume] [--seed S]\n"
    "                    [--device D] [--val DIR] [--val-every N] [--checkpoint-minutes M]\n"
    "                    [--cache DIR] [--threads N] [--profile]\n"
    "\n"
    "Trains an SNC model (DESIGN.md) on a folder of meshes, for one rate weight lambda or,\n"
    "with --rates N, one variable-rate model: N rows of per-channel latent gains, lambda\n"
    "log-spaced over LO..HI, one row drawn per step (row 0: the highest lambda, the\n"
    "smallest files; `sirvdb compress --rate R` interpolates between rows).\n"
    "Each mesh becomes its narrow-band SDF (SIR, as mesh2vdb makes it) at every K it is\n"
    "drawn at, built on first use and cached (a checked binary file per mesh and K, named\n"
    "by the mesh's content), so a second run starts at once. Each step trains on one\n"
    "crop: a random mesh and K, a window of 64 to 96 voxels a side around a random\n"
    "surface voxel (redrawn until it holds 2000 voxels, shrunk above 150000), one of the\n"
    "48 rotations and reflections of the cube (exact on the grid), and a random offset\n"
    "by a multiple of 4 (the latent cells stay aligned).\n"
    "A crop depends only on the seed and the step number, so --resume continues the very\n"
    "same run. A fixed seed on one device gives the same model twice.\n"
    "\n"
    "Every 10 s a progress line gives the step, the loss and its terms (MAE of the\n"
    "truncated SDF, occupancy BCE in bits, rate in bits per input voxel), the gradient\n"
    "norm, the learning rate, voxels per second, the network's nominal GFLOP/s (forward and\n"
    "backward, 27 taps per SConv3) and the time left. Every M minutes the\n"
    "trainer's state goes to MODEL.snc.ckpt and the current model to MODEL.snc (an\n"
    "interrupted run, Ctrl-C included, still leaves a usable model). Validation encodes\n"
    "and decodes whole SIRs with the exported model through the real codec (compress /\n"
    "decompress) and reports bits per input vertex, file bytes and Chamfer-L1 (surface\n"
    "and paper protocols of `sirvdb eval`) against the input meshes, and the share of the\n"
    "true voxels the decoder kept at each level (the occupancy heads). At the end the model\n"
    "(int8 weights and integer CDF tables) is written to MODEL.snc and a text record of\n"
    "the run to MODEL.txt. Files are written atomically.\n"
    "\n"
    "options:\n"
    "  --lambda L[,HI]  rate weight in the loss as the reference implementation means it:\n"
    "                 L per 8192 bits of the crop's whole mesh band (the reference's\n"
    "                 entropy_weight, 0.01 there), i.e. L x N / 8192 per input voxel for a\n"
    "                 band of N voxels; LO,HI: the range of a variable-rate model (required)\n"
    "  --lambda-voxel L  instead: L per input voxel whatever the band (one rate; the\n"
    "                 convention of the models made before the reference's)\n"
    "  --rates N      rate rows of a variable-rate model, 2..64, with --lambda LO,HI\n"
    "  --out MODEL    output model, must end in .snc (required)\n"
    "  --data DIR     folder of training meshes (.obj .ply .off .stl; default\n"
    "                 ../shared/meshes/train)\n"
    "  --res LIST     resolutions K drawn per step, comma-separated, 16..2048\n"
    "                 (default 128,192,256,384; with --resume, the checkpoint's own)\n"
    "  --steps N      total steps (default 20000; with --resume, the new total)\n"
    "  --lr LR        peak Adam learning rate (default 1e-4): linear warm-up over the first\n"
    "                 200 steps (a tenth of the run if shorter), then cosine decay to 0.1x\n"
    "                 at the last step\n"
    "  --bce-weight W  weight of the occupancy loss (each level's mean BCE in bits, summed;\n"
    "                 default 0.01 as the reference; with --resume, the checkpoint's unless\n"
    "                 given, and kept in the checkpoints written from then on)\n"
    "  --init MODEL   start from this model (.snc, or `default`): fine-tuning on your own\n"
    "                 data; without it a random He-normal init from the seed\n"
    "  --check-resume  load MODEL.snc.ckpt, evaluate the next step and compare its loss\n"
    "                 with the one the checkpoint recorded (exit 1 unless bit-exact)\n"
    "  --resume       continue from MODEL.snc.ckpt: weights, Adam moments, step count,\n"
    "                 lambda and seed come from the checkpoint\n"
    "  --seed S       seed of the init, the crops and the rate noise (default 1)\n"
    "  --batch N      crops per step, 1..256 (default 1; with --resume, the checkpoint's):\n"
    "                 one Adam step on their mean gradient. Under `mpirun -np R` (a build\n"
    "                 with OpenMPI) the R processes share each step's N crops (N a\n"
    "                 multiple of R) and sum their gradients in crop order, so the run\n"
    "                 equals one process with --batch N bit for bit; rank 0 writes the\n"
    "                 files and prints\n"
    "  --device D     OpenCL device: an index or name from `sirvdb devices`, or gpu|cpu,\n"
    "                 or ref (the plain C reference: slow, for checking the kernels)\n"
    "                 (default: SIRVDB_DEVICE, else the first GPU, else the CPU)\n"
    "  --val DIR      validation meshes (default ../shared/meshes/val, skipped with a\n"
    "                 note when that folder does not exist); `none`: no validation\n"
    "  --val-every N  validate every N steps (default 2000; 0: only at the end)\n"
    "  --val-count N  validation meshes, spread over the sorted folder (default 6)\n"
    "  --val-res K    validation resolution (default 128)\n"
    "  --val-samples N  points per surface for the Chamfer distances (default 20000;\n"
    "                 `sirvdb eval` uses 100000)\n"
    "  --checkpoint-minutes M  minutes between checkpoints (default 5; 0: only at the end)\n"
    "  --cache DIR    SIR cache folder (default MODEL.snc.cache next to the model)\n"
    "  --log-every N  also print a progress line every N steps (default 0: by time only)\n"
    "  --threads N    threads for building SIRs and for validation metrics (default: all)\n"
    "  --profile      at the end, where the steps' time went (waiting for crops, weights,\n"
    "                 forward and backward kernels, host maps, host loss terms, update)\n"
    "                 and the FLOP rate, nominal and over the neighbours present;\n"
    "                 drains the device queue between phases, so steps run a little slower\n";

/* ---- options ---- */

typedef struct train_args {
    const char *data, *out, *init, *device, *val, *cache;
    int res[MAX_RES], nres;
    double lambda, lambda_hi, lr; /* lambda: the reference's lambda_kb (lowest of a range) */
    double bce_weight;            /* the occupancy BCE's weight (the trainer's, after a resume) */
    int nrates;                   /* rate rows of a variable-rate model (0: one rate) */
    int per_voxel;                /* --lambda-voxel: lambda per input voxel, as before */
    long steps, val_every, val_count, val_res, val_samples, log_every, threads, batch;
    double ckpt_min;
    uint64_t seed;
    int resume, have_lambda, have_seed, profile, check_resume, res_given, lr_given, batch_given, bce_given;
    int val_default; /* --val not given */
} train_args;

/* Parses "128,192,256" into a->res. */
static int parse_res(const char *cmd, const char *s, train_args *a)
{
    a->nres = 0;
    const char *p = s;
    while (p && *p) {
        char *end;
        long v = strtol(p, &end, 10);
        if (end == p || (*end && *end != ',') || v < SV_RES_MIN || v > SV_RES_MAX || a->nres == MAX_RES)
            return cli_usage_error(cmd, "--res needs up to %d comma-separated integers in [%d, %d], got '%s'",
                                   MAX_RES, SV_RES_MIN, SV_RES_MAX, s);
        a->res[a->nres++] = (int)v;
        p = *end ? end + 1 : end;
    }
    if (a->nres == 0) return cli_usage_error(cmd, "--res needs a value");
    return 0;
}

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* Returns 0, or the exit status of a usage error (or of --help, -1 for "exit 0"). */
static int parse_args(int argc, char **argv, train_args *a)
{
    const char *cmd = "train";
    memset(a, 0, sizeof *a);
    a->data = "../shared/meshes/train";
    a->val = "../shared/meshes/val";
    a->val_default = 1;
    a->res[0] = 128, a->res[1] = 192, a->res[2] = 256, a->res[3] = 384, a->nres = 4;
    a->lr = 1e-4;
    a->steps = 20000;
    a->batch = 1;
    a->val_every = 2000, a->val_count = 6, a->val_res = 128, a->val_samples = 20000;
    a->ckpt_min = 5.0;
    a->seed = 1;
    for (int i = 1; i < argc; i++) {
        const char *o = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        long n;
        if (cli_is_help(o)) {
            fputs(train_help, stdout);
            return -1;
        }
        /* every option but --resume, --check-resume and --profile takes a value */
        if (strcmp(o, "--resume") == 0 || strcmp(o, "--profile") == 0 || strcmp(o, "--check-resume") == 0) {
            if (o[2] == 'r') a->resume = 1;
            else if (o[2] == 'c') a->resume = a->check_resume = 1;
            else a->profile = 1;
            continue;
        }
        if (strncmp(o, "--", 2) != 0) return cli_usage_error(cmd, "unexpected argument '%s'", o);
        static const char *const valued[] = {"--data", "--out", "--init", "--device", "--val", "--cache",
                                             "--res", "--lambda", "--lambda-voxel", "--rates", "--lr", "--steps", "--val-every",
                                             "--val-count", "--val-res", "--val-samples", "--log-every",
                                             "--threads", "--checkpoint-minutes", "--seed", "--batch", "--bce-weight"};
        int known = 0;
        for (size_t k = 0; k < sizeof valued / sizeof *valued; k++) known |= strcmp(o, valued[k]) == 0;
        if (!known) return cli_usage_error(cmd, "unknown option '%s'", o);
        if (!v || !*v) return cli_usage_error(cmd, "%s needs a value", o);
        i++;
        if (!strcmp(o, "--data")) a->data = v;
        else if (!strcmp(o, "--out")) a->out = v;
        else if (!strcmp(o, "--init")) a->init = v;
        else if (!strcmp(o, "--device")) a->device = v;
        else if (!strcmp(o, "--val")) a->val = v, a->val_default = 0;
        else if (!strcmp(o, "--cache")) a->cache = v;
        else if (!strcmp(o, "--res")) {
            if (parse_res(cmd, v, a)) return 2;
            a->res_given = 1;
        } else if (!strcmp(o, "--lambda")) {
            char lo[64];
            const char *comma = strchr(v, ',');
            snprintf(lo, sizeof lo, "%.*s", comma ? (int)(comma - v) : (int)strlen(v), v);
            if (cli_double(cmd, o, lo, 0.0, 1000.0, &a->lambda)) return 2;
            a->lambda_hi = a->lambda;
            if (comma && cli_double(cmd, o, comma + 1, a->lambda, 1000.0, &a->lambda_hi)) return 2;
            a->have_lambda = 1, a->per_voxel = 0;
        } else if (!strcmp(o, "--lambda-voxel")) {
            if (cli_double(cmd, o, v, 0.0, 1000.0, &a->lambda)) return 2;
            a->lambda_hi = a->lambda;
            a->have_lambda = 1, a->per_voxel = 1;
        } else if (!strcmp(o, "--rates")) {
            if (cli_int(cmd, o, v, 1, SV_SNC_MAX_RATES, &n)) return 2;
            a->nrates = n == 1 ? 0 : (int)n;
        } else if (!strcmp(o, "--lr")) {
            if (cli_double(cmd, o, v, 1e-9, 1.0, &a->lr)) return 2;
            a->lr_given = 1;
        } else if (!strcmp(o, "--bce-weight")) {
            if (cli_double(cmd, o, v, 0.0, 100.0, &a->bce_weight)) return 2;
            a->bce_given = 1;
        } else if (!strcmp(o, "--checkpoint-minutes")) {
            if (cli_double(cmd, o, v, 0.0, 1e6, &a->ckpt_min)) return 2;
        } else if (!strcmp(o, "--seed")) {
            if (cli_int(cmd, o, v, 0, LONG_MAX, &n)) return 2;
            a->seed = (uint64_t)n, a->have_seed = 1;
        } else if (!strcmp(o, "--batch")) {
            if (cli_int(cmd, o, v, 1, MAX_BATCH, &a->batch)) return 2;
            a->batch_given = 1;
        } else {
            struct {
                const char *name;
                long lo, hi;
                long *dst;
            } ints[] = {
                {"--steps", 1, 1000000000L, &a->steps},
                {"--val-every", 0, LONG_MAX, &a->val_every},
                {"--val-count", 1, 10000, &a->val_count},
                {"--val-res", SV_RES_MIN, SV_RES_MAX, &a->val_res},
                {"--val-samples", 100, 10000000L, &a->val_samples},
                {"--log-every", 0, LONG_MAX, &a->log_every},
                {"--threads", 1, 1024, &a->threads},
            };
            for (size_t k = 0; k < sizeof ints / sizeof *ints; k++)
                if (!strcmp(o, ints[k].name) && cli_int(cmd, o, v, ints[k].lo, ints[k].hi, ints[k].dst)) return 2;
        }
    }
    if (!a->have_lambda && !a->resume) return cli_usage_error(cmd, "needs --lambda L");
    if (a->have_lambda && a->lambda_hi > a->lambda && a->nrates < 2)
        return cli_usage_error(cmd, "--lambda LO,HI needs --rates N (2 or more rate rows)");
    if (a->nrates >= 2 && a->per_voxel) return cli_usage_error(cmd, "--rates takes --lambda LO,HI, not --lambda-voxel");
    if (a->have_lambda && a->nrates >= 2 && !(a->lambda > 0.0 && a->lambda_hi > a->lambda))
        return cli_usage_error(cmd, "--rates %d needs --lambda LO,HI with 0 < LO < HI", a->nrates);
    if (!a->out) return cli_usage_error(cmd, "needs --out MODEL.snc");
    if (!sv_path_has_ext(a->out, ".snc")) return cli_usage_error(cmd, "--out must be a .snc file, got '%s'", a->out);
    if (!is_dir(a->data)) return cli_usage_error(cmd, "--data: no such folder: %s", a->data);
    if (!strcmp(a->val, "none")) a->val = NULL;
    else if (!is_dir(a->val)) {
        if (!a->val_default) return cli_usage_error(cmd, "--val: no such folder: %s", a->val);
        printf("note: no validation folder %s; validation skipped\n", a->val);
        a->val = NULL;
    }
    return 0;
}

/* ---- learning rate, sidecar state, record ---- */

/* The schedule of --help: warm-up, then cosine decay from lr to FINAL_LR * lr. */
static double lr_at(double lr, long step, long steps)
{
    long warm = steps / 10 < WARMUP_STEPS ? steps / 10 : WARMUP_STEPS;
    if (step < warm) return lr * (double)(step + 1) / (double)warm;
    double p = steps - warm > 1 ? (double)(step - warm) / (double)(steps - warm - 1) : 1.0;
    if (p > 1.0) p = 1.0;
    return lr * (FINAL_LR + (1.0 - FINAL_LR) * 0.5 * (1.0 + cos(3.14159265358979323846 * p)));
}

/* What the checkpoint sidecar (<out>.ckpt.data) holds beyond the trainer's state: the
 * sampler needs only the seed and the step (crops are seeded per step), plus the time
 * already spent for the record. */
typedef struct sidecar {
    uint64_t seed, step;
    double lambda, lambda_hi, wall_s;
    int nrates, per_voxel;
    double probe; /* the loss of the next step, evaluated when the checkpoint was made (NAN: none) */
    double lr;    /* the run's peak learning rate (0: not recorded) */
    int batch;    /* crops per step (not recorded: 1) */
    char res[128];
} sidecar;

static int sidecar_write(const char *path, const sidecar *s)
{
    char buf[640];
    int n = snprintf(buf, sizeof buf,
                     "sirvdb-train 2\nseed %" PRIu64 "\nstep %" PRIu64 "\nlambda %.17g\nwall_s %.3f\nres %s\n"
                     "lambda_hi %.17g\nrates %d\nper_voxel %d\nprobe %.17g\nlr %.17g\nbatch %d\n",
                     s->seed, s->step, s->lambda, s->wall_s, s->res, s->lambda_hi, s->nrates, s->per_voxel,
                     s->probe, s->lr, s->batch);
    return sv_write_file(path, buf, (size_t)n);
}

/* Reads version 2, or version 1 (one rate, lambda per voxel). */
static int sidecar_read(const char *path, sidecar *s)
{
    memset(s, 0, sizeof *s);
    FILE *f = fopen(path, "r");
    if (!f) return sv_fail("%s: cannot read the checkpoint's sampler state", path);
    char magic[32] = "";
    int version = 0;
    int ok = fscanf(f, "%31s %d seed %" SCNu64 " step %" SCNu64 " lambda %lf wall_s %lf res %127s", magic, &version,
                    &s->seed, &s->step, &s->lambda, &s->wall_s, s->res) == 7 &&
             !strcmp(magic, "sirvdb-train") && (version == 1 || version == 2);
    s->lambda_hi = s->lambda, s->per_voxel = 1, s->probe = NAN, s->batch = 1;
    if (ok && version == 2) {
        ok = fscanf(f, " lambda_hi %lf rates %d per_voxel %d", &s->lambda_hi, &s->nrates, &s->per_voxel) == 3 &&
             s->nrates >= 0 && s->nrates <= SV_SNC_MAX_RATES && s->lambda_hi >= s->lambda;
        char word[64] = "";
        if (ok && fscanf(f, " probe %63s", word) == 1) s->probe = strtod(word, NULL); /* "nan" reads as NAN */
        if (ok && fscanf(f, " lr %lf", &s->lr) != 1) s->lr = 0;
        if (ok && (fscanf(f, " batch %d", &s->batch) != 1 || s->batch < 1 || s->batch > MAX_BATCH)) s->batch = 1;
    }
    fclose(f);
    return ok ? 0 : sv_fail("%s: not a sirvdb training state file", path);
}

/* lambda of rate row r: log-spaced from the range's top (row 0, the smallest files) to its
 * bottom (the last row, the best quality). */
static double row_lambda(const sidecar *s, int r)
{
    if (s->nrates < 2) return s->lambda;
    return s->lambda_hi * pow(s->lambda / s->lambda_hi, (double)r / (double)(s->nrates - 1));
}

/* Crop slot j of a step draws from a hash of the seed, the step and j (slot 0 as before
 * batches: a run of one crop per step keeps its crops), so --resume repeats it. */
static uint64_t slot_hash(uint64_t h, int slot) { return slot ? sv_td_hash(h ^ 0x62617463ull, (uint64_t)slot) : h; }
static uint64_t crop_seed(const sidecar *s, long step, int slot)
{
    return slot_hash(sv_td_hash(s->seed, (uint64_t)step), slot);
}

/* The rate row of a crop: drawn from the seed, the step and the slot. */
static int step_row(const sidecar *s, long step, int slot)
{
    uint64_t h = slot_hash(sv_td_hash(s->seed ^ 0x72617465ull, (uint64_t)step), slot);
    return s->nrates < 2 ? 0 : (int)(h % (uint64_t)s->nrates);
}

/* Sets the trainer's rate row, rate weight and noise seed for crop slot of step (a crop
 * from a band of band voxels). */
static int set_step_rate(sv_trainer *t, const sidecar *s, long step, int slot, size_t band)
{
    sv_train_opts so = *sv_trainer_opts(t);
    so.seed = slot_hash(s->seed, slot); /* each crop of a step its own rate noise */
    so.rate = step_row(s, step, slot);
    double lk = row_lambda(s, so.rate);
    so.lambda = s->per_voxel ? lk : sv_train_lambda_voxel(lk, band);
    return sv_trainer_set_opts(t, &so);
}

/* A model that has no rate rows yet gets nrates, with gains that start each row near its
 * lambda (about a third of the bits' scale per factor of lambda: g ~ lambda^(-1/3) against
 * INIT_LAMBDA, the one-rate model's operating point), inverse gains their reciprocals. */
#define INIT_LAMBDA 0.0015
static int init_rates(sv_snc_model *m, const sidecar *s)
{
    if (m->nrates == s->nrates) return 0;
    if (m->nrates != 0)
        return sv_fail("the initial model has %d rate rows, the run %d", m->nrates, s->nrates);
    if (sv_snc_model_set_rates(m, s->nrates)) return -1;
    for (int r = 0; r < s->nrates; r++) {
        double g = pow(row_lambda(s, r) / INIT_LAMBDA, -1.0 / 3.0);
        for (int c = 0; c < m->arch.width; c++) {
            m->gain[(size_t)r * (size_t)m->arch.width + (size_t)c] = (float)g;
            m->igain[(size_t)r * (size_t)m->arch.width + (size_t)c] = (float)(1.0 / g);
        }
    }
    return 0;
}

static void res_list(const train_args *a, char *buf, size_t n)
{
    size_t k = 0;
    buf[0] = 0;
    for (int i = 0; i < a->nres && k < n; i++)
        k += (size_t)snprintf(buf + k, n - k, "%s%d", i ? "," : "", a->res[i]);
}

/* ---- validation through the real codec ---- */

typedef struct val_result {
    int meshes, empty;           /* evaluated, decoded to no surface */
    double bits_per_vertex;      /* means over the evaluated meshes */
    double bytes;
    double surface_chamfer, chamfer;
    int stages;
    double kept_right[SV_SIRZ_MAX_STAGES]; /* share of the true voxels the decoder kept, per level */
    double seconds;
} val_result;

typedef struct val_ctx {
    sv_dataset *d;
    size_t idx[64];
    sv_mesh ref[64];
    int n, res;
    sv_eval_opts eo;
    const sv_nn_backend *be; /* the trainer's (its forward ops) */
} val_ctx;

static int validate(val_ctx *v, const sv_trainer *t, val_result *r)
{
    memset(r, 0, sizeof *r);
    double t0 = sv_now();
    sv_snc_model m;
    if (sv_trainer_export(t, &m)) return -1;
    int rc = 0;
    for (int k = 0; k < v->n && !rc; k++) {
        const char *path = sv_dataset_path(v->d, v->idx[k]);
        const sv_sir *sir;
        uint8_t *buf = NULL;
        size_t nb = 0;
        sv_sir dec = {0};
        sv_sparse kept[SV_SIRZ_MAX_STAGES] = {{0}};
        sv_mesh test = {0};
        sv_metrics met;
        r->stages = m.arch.stages;
        rc = sv_dataset_sir(v->d, v->idx[k], v->res, &sir);
        if (!rc) rc = sv_codec_encode(sir, &m, v->be, sv_snc_default_rate(&m), &buf, &nb, NULL);
        if (!rc) rc = sv_codec_decode(buf, nb, path, &m, v->be, 0, &dec, NULL, kept);
        if (!rc) rc = sv_codec_kept_share(sir, kept, r->stages, r->kept_right);
        for (int s = 0; s < r->stages; s++) sv_sparse_free(&kept[s]);
        if (!rc) rc = sv_sir_mesh(&dec, &test);
        if (!rc && test.nfaces == 0) r->empty++; /* an untrained model may decode nothing */
        else if (!rc && !(rc = sv_eval(&v->ref[k], &test, &v->eo, &met))) {
            r->meshes++;
            r->bits_per_vertex += 8.0 * (double)nb / (double)v->ref[k].nverts;
            r->bytes += (double)nb;
            r->surface_chamfer += met.surface_chamfer_l1;
            r->chamfer += met.chamfer_l1;
        }
        if (rc) sv_fail("validation on %s: %s", path, sv_last_error());
        free(buf);
        sv_sir_free(&dec);
        sv_mesh_free(&test);
    }
    sv_snc_model_free(&m);
    if (r->meshes) {
        r->bits_per_vertex /= r->meshes, r->bytes /= r->meshes;
        r->surface_chamfer /= r->meshes, r->chamfer /= r->meshes;
    }
    for (int s = 0; s < r->stages && v->n; s++) r->kept_right[s] /= v->n;
    r->seconds = sv_now() - t0;
    return rc;
}

static void val_print(FILE *f, const val_ctx *v, const val_result *r, uint64_t step)
{
    fprintf(f, "validation at step %" PRIu64 " (%d meshes, K=%d): ", step, v->n, v->res);
    if (r->meshes)
        fprintf(f, "%.2f bits per vertex, %.0f bytes, surface chamfer-L1 %.6f, paper chamfer-L1 %.6f", r->bits_per_vertex,
                r->bytes, r->surface_chamfer, r->chamfer);
    else
        fprintf(f, "no surface decoded");
    if (r->empty) fprintf(f, " (%d decoded to an empty surface)", r->empty);
    fprintf(f, "; true voxels kept:");
    for (int s = 0; s < r->stages; s++)
        fprintf(f, "%s %.1f%% at stride %d", s ? "," : "", 100 * r->kept_right[s], 1 << s);
    fprintf(f, " [%.1f s]\n", r->seconds);
}

static int val_open(val_ctx *v, const char *dir, const sv_td_opts *to, const train_args *a, const sv_nn_backend *be)
{
    memset(v, 0, sizeof *v);
    v->be = be;
    v->res = (int)a->val_res;
    v->eo = sv_eval_defaults();
    v->eo.samples = (size_t)a->val_samples;
    v->eo.threads = (int)a->threads;
    if (sv_dataset_open(&v->d, dir, to)) return -1;
    size_t total = sv_dataset_count(v->d);
    long want = a->val_count < 64 ? a->val_count : 64;
    v->n = (int)((size_t)want < total ? (size_t)want : total);
    for (int k = 0; k < v->n; k++) {
        v->idx[k] = (size_t)k * total / (size_t)v->n; /* spread over the sorted names (categories) */
        const char *p = sv_dataset_path(v->d, v->idx[k]);
        if (sv_mesh_read(p, &v->ref[k]) || sv_mesh_validate(&v->ref[k], p)) return -1;
    }
    return 0;
}

static void val_close(val_ctx *v)
{
    for (int k = 0; k < v->n; k++) sv_mesh_free(&v->ref[k]);
    sv_dataset_free(v->d);
    memset(v, 0, sizeof *v);
}

/* ---- the run ---- */

static volatile sig_atomic_t interrupted;

static void on_signal(int sig)
{
    (void)sig;
    interrupted = 1;
}

/* The next step's crop, drawn on a thread while the device runs this step (reading a
 * cached SIR can take as long as a step). Crops depend only on their seed, so this
 * changes nothing in the run. */
typedef struct prefetch {
    sv_dataset *d;
    const int *res;
    int nres;
    uint64_t seed;
    sv_sparse crop;
    sv_crop_info info;
    size_t band;   /* voxels of the whole band the crop came from */
    int rc, running, ready; /* ready: joined, the crop waits in crop */
    char err[512];
    pthread_t th;
} prefetch;

static void *prefetch_run(void *p)
{
    prefetch *f = p;
    f->rc = sv_dataset_sample(f->d, f->res, f->nres, f->seed, &f->crop, &f->info);
    f->band = f->rc ? 0 : f->info.band;
    if (f->rc) snprintf(f->err, sizeof f->err, "%s", sv_last_error());
    return NULL;
}

static int prefetch_start(prefetch *f, uint64_t seed)
{
    f->seed = seed;
    f->rc = 0;
    f->ready = 0;
    if (pthread_create(&f->th, NULL, prefetch_run, f)) return sv_fail("cannot start the data thread");
    f->running = 1;
    return 0;
}

/* Waits for the crop under way and hands it over (crop owns it then). */
/* Waits for the crop under way; it stays in f for prefetch_take. */
static int prefetch_wait(prefetch *f)
{
    if (f->running) {
        pthread_join(f->th, NULL);
        f->running = 0, f->ready = 1;
    }
    if (!f->ready) return sv_fail("no crop under way");
    return f->rc ? sv_fail("%s", f->err) : 0;
}

/* How often a crop that failed is drawn again (the same seed: the same crop) before the
 * run stops: a long run should outlive a passing failure (a starved reader, a full disk
 * that frees up), not a permanent one. */
#define CROP_RETRIES 2
#define CROP_RETRY_WAIT_S 10

static int prefetch_take(prefetch *f, sv_sparse *crop, size_t *band)
{
    memset(crop, 0, sizeof *crop);
    for (int retry = 1; prefetch_wait(f) && f->ready && retry <= CROP_RETRIES; retry++) {
        fprintf(stderr, "warning: %s; drawing the crop again in %d s (%d of %d)\n", f->err, CROP_RETRY_WAIT_S,
                retry, CROP_RETRIES);
        sleep(CROP_RETRY_WAIT_S);
        sv_sparse_free(&f->crop);
        prefetch_run(f); /* on this thread, the same seed */
    }
    if (prefetch_wait(f)) return -1;
    f->ready = 0;
    *band = f->band; /* written by the thread: read after the join */
    *crop = f->crop;
    memset(&f->crop, 0, sizeof f->crop);
    return f->rc ? sv_fail("%s", f->err) : 0;
}

/* Running sums of step statistics. */
typedef struct acc {
    double loss, mae, bce, bpv, gnorm, voxels, flops, useful_flops;
    long n;
} acc;

static void acc_add(acc *a, const sv_train_stats *s)
{
    a->loss += s->loss, a->mae += s->mae, a->bce += s->bce, a->bpv += s->bpv, a->gnorm += s->grad_norm;
    a->voxels += (double)s->voxels, a->flops += s->flops, a->useful_flops += s->useful_flops;
    a->n++;
}

static void fmt_time(double s, char *buf, size_t n)
{
    long t = s > 0 && s < 1e9 ? (long)(s + 0.5) : 0;
    if (t >= 3600) snprintf(buf, n, "%ldh%02ldm", t / 3600, t / 60 % 60);
    else if (t >= 60) snprintf(buf, n, "%ldm%02lds", t / 60, t % 60);
    else snprintf(buf, n, "%lds", t);
}

/* The loss the next step will have (its crop, rate row and weight), without taking it:
 * what a run resumed from a checkpoint must reproduce. The crop: pf's when it holds the
 * next one (it is not the data thread's while this runs), else drawn here from d. */
static int probe_loss(sv_trainer *t, prefetch *pf, sv_dataset *d, const train_args *a, const sidecar *sc,
                      double *loss)
{
    long step = (long)sv_trainer_steps(t);
    sv_sparse own = {0};
    const sv_sparse *crop = &own;
    size_t band;
    int rc = 0;
    if (pf && pf->seed == crop_seed(sc, step, 0) && (pf->running || pf->ready)) {
        rc = prefetch_wait(pf);
        crop = &pf->crop, band = pf->band;
    } else {
        sv_crop_info ci;
        rc = sv_dataset_sample(d, a->res, a->nres, crop_seed(sc, step, 0), &own, &ci);
        band = ci.band;
    }
    sv_train_stats st = {0};
    if (!rc) rc = set_step_rate(t, sc, step, 0, band);
    if (!rc) rc = sv_trainer_eval(t, crop, &st);
    sv_sparse_free(&own);
    *loss = st.loss;
    return rc;
}

/* Checkpoint: trainer state, sampler sidecar with the next step's loss (probe_loss), and
 * the model as it stands. */
static int checkpoint(sv_trainer *t, const char *ckpt, const char *side, const char *out, sidecar *sc,
                      prefetch *pf, sv_dataset *d, const train_args *a)
{
    sv_snc_model m;
    sc->step = sv_trainer_steps(t);
    if (probe_loss(t, pf, d, a, sc, &sc->probe)) return -1;
    if (sv_trainer_save_state(t, ckpt) || sidecar_write(side, sc)) return -1;
    if (sv_trainer_export(t, &m)) return -1;
    int rc = sv_snc_model_save(&m, out);
    sv_snc_model_free(&m);
    return rc;
}

/* The device line of the logs: the OpenCL device's name, or "C reference". */
static const char *device_name(const sv_backend *bk) { return bk->be.ctx ? bk->cl.info.name : bk->name; }

static int write_record(const char *path, int argc, char **argv, const train_args *a, size_t nmeshes,
                        const char *cache, const sidecar *sc, long first, double session_s, const sv_backend *bk,
                        const acc *fin, const acc *all, double steps_s, const val_ctx *v, const val_result *vr,
                        int have_val)
{
    char *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    if (!f) return sv_fail("out of memory");
    fprintf(f, "sirvdb train record (sirvdb %s)\n\ncommand: sirvdb", SIRVDB_VERSION);
    for (int i = 0; i < argc; i++) fprintf(f, strpbrk(argv[i], " \t'\"") ? " '%s'" : " %s", argv[i]);
    time_t now = time(NULL);
    char date[64];
    strftime(date, sizeof date, "%Y-%m-%d %H:%M:%S UTC", gmtime(&now));
    char res[128], wall[32];
    res_list(a, res, sizeof res);
    fmt_time(sc->wall_s, wall, sizeof wall);
    fprintf(f, "\nfinished: %s\n", date);
    fprintf(f, "model: %s\n", a->out);
    fprintf(f, "data: %s (%zu meshes), SIR cache %s\n", a->data, nmeshes, cache);
    fprintf(f, "resolutions K: %s (band 1.0)\n", res);
    fprintf(f, "crops: window 64..96 around a surface voxel, 2000..150000 voxels, 48 cube symmetries, offsets 0..28 step 4\n");
    if (sc->nrates >= 2)
        fprintf(f, "lambda: %d rate rows, %.6g (row 0) to %.6g (row %d), log-spaced, per 8192 bits of a mesh's whole band "
                "(the reference's entropy_weight), one row drawn per step\n",
                sc->nrates, sc->lambda_hi, sc->lambda, sc->nrates - 1);
    else
        fprintf(f, "lambda: %.6g %s\n", a->lambda, sc->per_voxel ? "per input voxel" : "per 8192 bits of a mesh's whole band");
    fprintf(f, "learning rate: Adam, peak %.3g, linear warm-up over %ld steps, cosine decay to %.3g at step %ld\n", a->lr,
            a->steps / 10 < WARMUP_STEPS ? a->steps / 10 : WARMUP_STEPS, a->lr * FINAL_LR, a->steps);
    fprintf(f, "occupancy BCE weight: %g (each level's mean BCE in bits, summed)\n", a->bce_weight);
    fprintf(f, "init: %s\n", a->init ? a->init : "random (He-normal, the seed)");
    fprintf(f, "steps: %" PRIu64 " (this session from step %ld)\n", sc->step, first);
    fprintf(f, "wall time: %s in all (%.1f s this session)\n", wall, session_s);
    fprintf(f, "seed: %" PRIu64 "\n", sc->seed);
    if (bk->be.ctx) fprintf(f, "device: %s (%s)\n", bk->cl.info.name, bk->cl.info.platform);
    else fprintf(f, "device: %s\n", bk->name);
    if (fin->n)
        fprintf(f, "final losses (mean of the last %ld steps): loss %.6g, mae %.6g, bce %.6g bits, rate %.6g bits per voxel, grad norm %.4g, %.0f voxels per crop\n",
                fin->n, fin->loss / fin->n, fin->mae / fin->n, fin->bce / fin->n, fin->bpv / fin->n, fin->gnorm / fin->n,
                fin->voxels / fin->n);
    if (all->voxels > 0 && steps_s > 0)
        fprintf(f, "throughput (this session): %.0f voxels/s, %.1f GFLOP/s nominal (%.2f MFLOP per voxel), %.1f GFLOP/s "
                "useful (neighbours present: %.2f MFLOP per voxel)\n",
                all->voxels / steps_s, all->flops / steps_s / 1e9, all->flops / all->voxels / 1e6,
                all->useful_flops / steps_s / 1e9, all->useful_flops / all->voxels / 1e6);
    if (have_val) {
        fprintf(f, "validation: %s, ", a->val);
        val_print(f, v, vr, sc->step);
    } else {
        fprintf(f, "validation: none\n");
    }
    fclose(f);
    int rc = sv_write_file(path, text, len);
    free(text);
    return rc;
}

/* --profile: the share of each phase in the steps' wall time. */
static void print_profile(sv_trainer *t, uint64_t steps, double steps_s, double wait_s, const acc *all)
{
    const char *const *names;
    const double *p = sv_trainer_profile(t, &names);
    if (!steps || steps_s <= 0.0) return;
    printf("profile over %" PRIu64 " steps, %.1f s (%.1f ms per step):\n", steps, steps_s, 1e3 * steps_s / (double)steps);
    double sum = wait_s;
    printf("  %-38s %8.1f s  %5.1f%%\n", "waiting for the next crop", wait_s, 100.0 * wait_s / steps_s);
    for (int i = 0; i < SV_TRAIN_T_COUNT; i++) {
        printf("  %-38s %8.1f s  %5.1f%%\n", names[i], p[i], 100.0 * p[i] / steps_s);
        sum += p[i];
    }
    printf("  %-38s %8.1f s  %5.1f%%\n", "other (learning rate, statistics)", steps_s - sum,
           100.0 * (steps_s - sum) / steps_s);
    double kern = p[SV_TRAIN_T_FORWARD] + p[SV_TRAIN_T_BACKWARD];
    if (all->voxels > 0 && kern > 0)
        printf("throughput: %.0f voxels/s; nominal %.2f MFLOP per voxel, %.1f GFLOP/s over whole steps, %.1f in the "
               "kernel phases; useful (neighbours present) %.2f MFLOP per voxel, %.1f GFLOP/s, %.1f in the kernel phases\n",
               all->voxels / steps_s, all->flops / all->voxels / 1e6, all->flops / steps_s / 1e9, all->flops / kern / 1e9,
               all->useful_flops / all->voxels / 1e6, all->useful_flops / steps_s / 1e9, all->useful_flops / kern / 1e9);
}

/* --resume: the run's own options from the checkpoint's sidecar (seed, lambda, rates,
 * resolutions and learning rate unless given), with a note where they override. */
static int resume_options(train_args *a, sidecar *sc, const char *side)
{
    sidecar old;
    if (sidecar_read(side, &old)) return -1;
    int rc = 0;
    if (a->have_seed && old.seed != a->seed)
        printf("note: the checkpoint was made with seed %" PRIu64 "; continuing with it\n", old.seed);
    if (!a->res_given && strcmp(old.res, sc->res)) { /* the run's own resolutions */
        if (parse_res("train", old.res, a)) {
            rc = -1;
            sv_fail("%s: bad resolution list '%s'", side, old.res);
        }
        res_list(a, sc->res, sizeof sc->res);
    } else if (strcmp(old.res, sc->res)) {
        printf("note: the checkpoint was made with --res %s, now %s\n", old.res, sc->res);
    }
    if (a->have_lambda && (old.lambda != a->lambda || old.lambda_hi != a->lambda_hi ||
                          old.per_voxel != a->per_voxel || old.nrates != a->nrates))
        printf("note: the checkpoint was made with lambda %g..%g%s, %d rate rows; continuing with it\n",
               old.lambda, old.lambda_hi, old.per_voxel ? " per voxel" : "", old.nrates);
    sc->seed = old.seed;
    a->lambda = sc->lambda = old.lambda;
    a->lambda_hi = sc->lambda_hi = old.lambda_hi;
    a->nrates = sc->nrates = old.nrates;
    a->per_voxel = sc->per_voxel = old.per_voxel;
    sc->wall_s = old.wall_s;
    sc->probe = old.probe;
    if (!a->lr_given && old.lr > 0) a->lr = old.lr; /* the run's own schedule */
    sc->lr = a->lr;
    if (!a->batch_given) a->batch = old.batch;
    else if (a->batch != old.batch)
        printf("note: the checkpoint was made with --batch %d, now %ld\n", old.batch, a->batch);
    return rc;
}

/* --check-resume: the next step's loss of the restored trainer against the one recorded
 * when the checkpoint was saved. Returns 0 when they agree bit for bit, else -1. */
static int check_resume(sv_trainer *t, sv_dataset *d, const train_args *a, sidecar *sc, const char *ckpt,
                        const char *side)
{
    double loss = NAN;
    if (probe_loss(t, NULL, d, a, sc, &loss)) return -1;
    double rel = fabs(loss - sc->probe) / fmax(fabs(sc->probe), 1e-300);
    printf("%s at step %" PRIu64 ": next step's loss %.17g, recorded %.17g: %s\n", ckpt, sv_trainer_steps(t), loss,
           sc->probe, loss == sc->probe ? "bit-exact" : isnan(sc->probe) ? "none recorded" : "differs");
    if (loss == sc->probe) return 0;
    if (isnan(sc->probe)) return sv_fail("%s: the checkpoint records no next-step loss", side);
    return sv_fail("the resumed step differs by %.3g relative (another device or kernel build?)", rel);
}

/* The run's first lines: where it starts and what it trains on. */
static void print_banner(const train_args *a, const sidecar *sc, const sv_dataset *d, const sv_backend *bk,
                         const char *ckpt, const char *cache_dir, long first)
{
    if (a->resume) printf("resuming %s at step %ld of %ld\n", ckpt, first, a->steps);
    else if (sv_file_exists(ckpt)) printf("note: starting afresh; %s will be overwritten (--resume continues it)\n", ckpt);
    if (sc->nrates >= 2)
        printf("training %s: %zu meshes in %s, K %s, %d rates, lambda %g..%g (per 8192 bits of a mesh), %ld steps, "
               "device %s, cache %s\n",
               a->out, sv_dataset_count(d), a->data, sc->res, sc->nrates, sc->lambda, sc->lambda_hi, a->steps,
               device_name(bk), cache_dir);
    else
        printf("training %s: %zu meshes in %s, K %s, lambda %g%s, %ld steps, device %s, cache %s\n", a->out,
               sv_dataset_count(d), a->data, sc->res, a->lambda,
               sc->per_voxel ? " per input voxel" : " per 8192 bits of a mesh", a->steps, device_name(bk), cache_dir);
    if (a->batch > 1 || sv_mpi_size() > 1)
        printf("batch: %ld crops per step (their mean gradient), %d per process on %d process%s\n", a->batch,
               (int)a->batch / sv_mpi_size(), sv_mpi_size(), sv_mpi_size() > 1 ? "es (mpirun)" : "");
    fflush(stdout);
}

int cmd_train(int argc, char **argv)
{
    const char *cmd = "train";
    train_args a;
    int u = parse_args(argc, argv, &a);
    if (u) return u < 0 ? 0 : u;
    if (sv_mpi_init(&argc, &argv)) return cli_report(cmd);
    if (sv_mpi_rank() > 0) { /* rank 0 prints, validates and writes the files */
        if (!freopen("/dev/null", "w", stdout)) return sv_mpi_finalize(), cli_report(cmd);
        a.val = NULL;
    }

    size_t ol = strlen(a.out);
    char *ckpt = malloc(ol + 16), *side = malloc(ol + 16), *record = malloc(ol + 16), *cache = malloc(ol + 16);
    if (!ckpt || !side || !record || !cache) {
        free(ckpt), free(side), free(record), free(cache);
        sv_fail("out of memory");
        return cli_report(cmd);
    }
    snprintf(ckpt, ol + 16, "%s.ckpt", a.out);
    snprintf(side, ol + 16, "%s.ckpt.data", a.out);
    snprintf(record, ol + 16, "%.*s.txt", (int)(ol - 4), a.out);
    snprintf(cache, ol + 16, "%s.cache", a.out);
    if (a.resume && !sv_file_exists(ckpt)) {
        sv_fail("--resume: no checkpoint %s", ckpt);
        free(ckpt), free(side), free(record), free(cache);
        return cli_report(cmd);
    }

    int rc = 0;
    sv_dataset *d = NULL;
    val_ctx v;
    memset(&v, 0, sizeof v);
    sv_snc_model init;
    memset(&init, 0, sizeof init);
    sv_backend bk;
    memset(&bk, 0, sizeof bk);
    sv_trainer *t = NULL;
    sidecar sc = {.seed = a.seed, .lambda = a.lambda, .lambda_hi = a.lambda_hi, .nrates = a.nrates,
                  .per_voxel = a.per_voxel, .lr = a.lr};
    res_list(&a, sc.res, sizeof sc.res);
    sv_td_opts to;
    sv_td_defaults(&to);
    to.cache_dir = a.cache ? a.cache : cache;
    to.threads = (int)a.threads;
    to.progress = 1;

    if (a.resume) rc = resume_options(&a, &sc, side);
    sc.batch = (int)a.batch;
    if (!rc && a.batch % sv_mpi_size())
        rc = sv_fail("--batch %ld: the %d processes need a multiple of %d crops per step", a.batch, sv_mpi_size(),
                     sv_mpi_size());
    if (!rc) rc = sv_dataset_open(&d, a.data, &to);
    if (!rc) rc = sv_backend_open(a.device, &bk);
    if (!rc) rc = sv_backend_add_backward(&bk);
    if (!rc && a.val) rc = val_open(&v, a.val, &to, &a, &bk.be);
    sv_snc_arch arch = sv_snc_default_arch();
    if (!rc) rc = a.init ? sv_model_open(a.init, &init) : sv_snc_model_init(&init, &arch, sc.seed);
    if (!rc) rc = init_rates(&init, &sc);
    if (!rc) {
        sv_train_opts o;
        sv_train_defaults(&o);
        o.lambda = a.lambda;
        o.lr = a.lr;
        o.seed = sc.seed;
        if (a.bce_given) o.bce_weight = a.bce_weight;
        rc = sv_trainer_create(&t, &init, &o, &bk.be);
    }
    /* the trainer's options (lambda, seed, the BCE weight) come back with its state */
    if (!rc && a.resume) rc = sv_trainer_load_state(t, ckpt);
    if (!rc && a.resume && a.bce_given && !a.check_resume && a.bce_weight != sv_trainer_opts(t)->bce_weight) {
        printf("note: occupancy BCE weight %g (the checkpoint's %g)\n", a.bce_weight, sv_trainer_opts(t)->bce_weight);
        sv_train_opts so = *sv_trainer_opts(t);
        so.bce_weight = a.bce_weight;
        rc = sv_trainer_set_opts(t, &so);
    }
    if (!rc) a.bce_weight = sv_trainer_opts(t)->bce_weight;
    if (rc) goto done;

    if (a.check_resume) { /* the next step's loss against the one recorded with the checkpoint */
        rc = check_resume(t, d, &a, &sc, ckpt, side);
        goto done;
    }
    long first = (long)sv_trainer_steps(t);
    print_banner(&a, &sc, d, &bk, ckpt, to.cache_dir, first);

    struct sigaction sa, old_int, old_term;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    interrupted = 0;
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);

    double t_start = sv_now(), t_print = t_start, t_ckpt = t_start;
    acc win = {0}, fin = {0}, all = {0}; /* the print window, the last steps, this session */
    sv_train_stats ring[RING];
    long nring = 0;
    double train_s = 0.0; /* time in sampling and steps since the last line (not validation) */
    double wait_s = 0.0, steps_s = 0.0; /* waiting for crops; whole steps (for --profile) */
    if (a.profile) sv_trainer_set_profile(t, 1);
    val_result vr;
    int have_val = 0;
    prefetch pf = {.d = d, .res = a.res, .nres = a.nres};
    /* this rank's crops: slots rank, rank + R, ... of each step's batch (R ranks) */
    const int R = sv_mpi_size(), me = sv_mpi_rank(), B = (int)a.batch, per = B / R;
    size_t np = 0;
    (void)sv_trainer_params(t, &np);
    float *gsum = malloc(np * sizeof *gsum), *gall = malloc(np * sizeof *gall * (size_t)R);
    sv_train_stats *sall = malloc(sizeof *sall * (size_t)R);
    if (!gsum || !gall || !sall) rc = sv_fail("out of memory");
    if (!rc && first < a.steps) rc = prefetch_start(&pf, crop_seed(&sc, first, me));
    for (long step = first; step < a.steps; step++) {
        int why = sv_mpi_max(rc ? 2 : interrupted ? 1 : 0); /* every rank leaves the loop at the same step */
        if (why == 2 && !rc) rc = sv_fail("another training process failed (its error is in its output)");
        if (why) {
            interrupted |= why == 1;
            break;
        }
        double ts = sv_now();
        double lr = lr_at(a.lr, step, a.steps);
        sv_trainer_set_lr(t, lr);
        sv_train_stats st = {0};
        for (int k = 0; k < per && !rc; k++) { /* round k: slots k R .. k R + R - 1, one per rank */
            int slot = k * R + me;
            sv_sparse crop;
            size_t band = 0;
            double tw = sv_now();
            rc = prefetch_take(&pf, &crop, &band);
            wait_s += sv_now() - tw;
            int more = k + 1 < per || step + 1 < a.steps; /* this rank's next crop */
            if (!rc && more) rc = prefetch_start(&pf, k + 1 < per ? crop_seed(&sc, step, slot + R) : crop_seed(&sc, step + 1, me));
            if (!rc) rc = set_step_rate(t, &sc, step, slot, band);
            if (!rc) rc = sv_trainer_eval(t, &crop, &st);
            sv_sparse_free(&crop);
            if (sv_mpi_max(rc != 0)) { /* every rank stops at the same point */
                if (!rc) rc = sv_fail("another training process failed (its error is in its output)");
                break;
            }
            /* every rank's gradient of this round, summed in slot order by every rank */
            if (sv_mpi_allgather(sv_trainer_grads(t), np * sizeof(float), gall) ||
                sv_mpi_allgather(&st, sizeof st, sall)) {
                rc = -1;
                break;
            }
            for (int r = 0; r < R; r++) {
                const float *g = gall + (size_t)r * np;
                if (k == 0 && r == 0) memcpy(gsum, g, np * sizeof *g);
                else for (size_t i = 0; i < np; i++) gsum[i] += g[i];
                acc_add(&win, &sall[r]);
                acc_add(&all, &sall[r]);
                ring[nring++ % RING] = sall[r];
            }
        }
        if (rc) break;
        if (B > 1) for (size_t i = 0; i < np; i++) gsum[i] /= (float)B; /* the mean gradient */
        sv_train_opts so = *sv_trainer_opts(t);
        so.seed = sc.seed; /* slot 0's noise seed again: the one the checkpoint keeps */
        if ((rc = sv_trainer_set_opts(t, &so)) ||
            (rc = sv_trainer_apply(t, gsum, B > 1 ? sv_train_grad_norm(gsum, np) : st.grad_norm)))
            break;
        train_s += sv_now() - ts;
        steps_s += sv_now() - ts;
        double now = sv_now();
        int last = step + 1 == a.steps;
        if (now - t_print >= PRINT_S || last || step == first || (a.log_every && (step + 1) % a.log_every == 0)) {
            double rate = train_s > 0 ? win.voxels / train_s : 0.0;
            double gflops = train_s > 0 ? win.flops / train_s / 1e9 : 0.0;
            double per_step = (now - t_start) / (double)(step + 1 - first);
            char eta[32];
            fmt_time(per_step * (double)(a.steps - step - 1), eta, sizeof eta);
            printf("step %ld/%ld  loss %.5f  mae %.5f  bce %.4f  bpv %.4f  |g| %.3g  lr %.3g  %.3gk vox/s  %.3g GFLOP/s  ETA %s\n",
                   step + 1, a.steps, win.loss / win.n, win.mae / win.n, win.bce / win.n, win.bpv / win.n,
                   win.gnorm / win.n, lr, rate / 1000.0, gflops, eta);
            fflush(stdout);
            memset(&win, 0, sizeof win);
            train_s = 0.0;
            t_print = now;
        }
        if (me == 0 && a.val && a.val_every && (step + 1) % a.val_every == 0 && !last) {
            if ((rc = validate(&v, t, &vr))) break;
            val_print(stdout, &v, &vr, (uint64_t)step + 1);
            fflush(stdout);
        }
        if (me == 0 && a.ckpt_min > 0 && sv_now() - t_ckpt >= 60.0 * a.ckpt_min && !last) {
            sc.wall_s += sv_now() - t_ckpt;
            t_ckpt = sv_now();
            if ((rc = checkpoint(t, ckpt, side, a.out, &sc, &pf, d, &a))) break;
            printf("checkpoint at step %ld: %s, %s\n", step + 1, ckpt, a.out);
            fflush(stdout);
        }
    }
    if (pf.running || pf.ready) { /* interrupted or failed: drop the crop under way, keep the error */
        if (pf.running) pthread_join(pf.th, NULL);
        sv_sparse_free(&pf.crop);
    }
    free(gsum), free(gall), free(sall);
    sigaction(SIGINT, &old_int, NULL);
    sigaction(SIGTERM, &old_term, NULL);
    if (a.profile && !rc) print_profile(t, sv_trainer_steps(t) - (uint64_t)first, steps_s, wait_s, &all);
    if (rc) goto done;

    sc.wall_s += sv_now() - t_ckpt;
    if (me > 0) { /* rank 0 writes the files */
        if (interrupted) rc = sv_fail("interrupted at step %" PRIu64 " (rank %d)", sv_trainer_steps(t), me);
        goto done;
    }
    if ((rc = checkpoint(t, ckpt, side, a.out, &sc, NULL, d, &a))) goto done;
    if (interrupted) {
        sv_fail("interrupted at step %" PRIu64 "; checkpoint %s and model %s written (continue with --resume)",
                sv_trainer_steps(t), ckpt, a.out);
        rc = -1;
        goto done;
    }
    if (a.val) {
        if ((rc = validate(&v, t, &vr))) goto done;
        val_print(stdout, &v, &vr, sv_trainer_steps(t));
        have_val = 1;
    }
    for (long k = 0; k < (nring < RING ? nring : RING); k++) acc_add(&fin, &ring[k]);
    rc = write_record(record, argc, argv, &a, sv_dataset_count(d), to.cache_dir, &sc, first, sv_now() - t_start, &bk,
                      &fin, &all, steps_s, &v, &vr, have_val);
    if (!rc) printf("wrote %s (%" PRIu64 " steps), %s, record %s\n", a.out, sv_trainer_steps(t), ckpt, record);

done:
    sv_trainer_free(t);
    sv_snc_model_free(&init);
    val_close(&v);
    sv_dataset_free(d);
    sv_backend_close(&bk);
    free(ckpt), free(side), free(record), free(cache);
    rc = rc ? cli_report(cmd) : 0;
    sv_mpi_finalize();
    return rc;
}
