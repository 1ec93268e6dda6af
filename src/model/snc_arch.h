/* The SNC network's architecture as data: the ordered list of its parameter tensors.
 * The model file (.snc) stores tensors in exactly this order, and the forward pass reads
 * them in this order, so this list is the one source of truth for both (DESIGN.md,
 * "The SNC network"). */
#ifndef SIRVDB_SNC_ARCH_H
#define SIRVDB_SNC_ARCH_H

#include <stddef.h>

/* Kinds of layers that own parameters; each has a weight tensor and a bias [cout]. */
typedef enum sv_layer_kind {
    SV_LAYER_LIN = 0,   /* per-voxel affine, weight [cin][cout] */
    SV_LAYER_SCONV3 = 1, /* submanifold 3x3x3, weight [27][cin][cout] */
    SV_LAYER_DOWN = 2,  /* kernel 2 stride 2, weight [8][cin][cout] */
    SV_LAYER_UP = 3     /* transposed kernel 2 stride 2, weight [8][cin][cout] */
} sv_layer_kind;

/* The shape of the network; the default model is {16, 5, 2}. */
typedef struct sv_snc_arch {
    int width;     /* channels of every hidden layer (16) */
    int res_units; /* Res units per Block (5) */
    int stages;    /* Down steps in the encoder = Up steps in the decoder (2) */
} sv_snc_arch;

/* One parameter-owning layer. */
typedef struct sv_layer_desc {
    char name[48]; /* e.g. "enc.block1.res3.conv2" */
    sv_layer_kind kind;
    int cin, cout;
} sv_layer_desc;

/* Parameters of the factorized entropy model per latent channel (Balle et al. 2018 with
 * filters (3, 3, 3)): matrices 1x3, 3x3, 3x3, 3x1 (24), biases 3+3+3+1 (10), tanh
 * factors 3+3+3 (9). With the default arch the whole model has 431,091 + 16 * 43 =
 * 431,779 parameters. */
#define SV_ENTROPY_PARAMS 43

/* The default architecture of DESIGN.md. */
sv_snc_arch sv_snc_default_arch(void);

/* Writes the layers of arch, in storage and execution order, into out (capacity cap);
 * returns how many there are in all (call with cap = 0 to count). */
size_t sv_snc_layers(const sv_snc_arch *arch, sv_layer_desc *out, size_t cap);

/* Number of weights of one layer (without the bias). */
size_t sv_layer_weights(const sv_layer_desc *l);

#endif
