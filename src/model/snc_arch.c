#include "snc_arch.h"

#include <stdio.h>

sv_snc_arch sv_snc_default_arch(void) { return (sv_snc_arch){16, 5, 2}; }

typedef struct {
    sv_layer_desc *out;
    size_t cap, n;
} layer_list;

static void add(layer_list *l, const char *prefix, const char *name, sv_layer_kind kind, int cin, int cout)
{
    if (l->n < l->cap) {
        sv_layer_desc *d = &l->out[l->n];
        snprintf(d->name, sizeof d->name, "%s.%s", prefix, name);
        d->kind = kind;
        d->cin = cin;
        d->cout = cout;
    }
    l->n++;
}

/* MLP(a, b, c) = Lin(a->b), ReLU, Lin(b->b), ReLU, Lin(b->c) */
static void mlp(layer_list *l, const char *prefix, int a, int b, int c)
{
    add(l, prefix, "lin1", SV_LAYER_LIN, a, b);
    add(l, prefix, "lin2", SV_LAYER_LIN, b, b);
    add(l, prefix, "lin3", SV_LAYER_LIN, b, c);
}

/* Block = Lin, res_units x (x + SConv3(ReLU(SConv3(x)))), Lin */
static void block(layer_list *l, const sv_snc_arch *a, const char *prefix)
{
    int w = a->width;
    add(l, prefix, "lin_in", SV_LAYER_LIN, w, w);
    for (int r = 0; r < a->res_units; r++) {
        char name[32];
        snprintf(name, sizeof name, "res%d.conv1", r);
        add(l, prefix, name, SV_LAYER_SCONV3, w, w);
        snprintf(name, sizeof name, "res%d.conv2", r);
        add(l, prefix, name, SV_LAYER_SCONV3, w, w);
    }
    add(l, prefix, "lin_out", SV_LAYER_LIN, w, w);
}

size_t sv_snc_layers(const sv_snc_arch *a, sv_layer_desc *out, size_t cap)
{
    layer_list l = {out, cap, 0};
    int w = a->width;
    char p[32];
    /* encoder: MLP(1, w, w), Block, (Down, Block) x stages, MLP(w, w, w) */
    mlp(&l, "enc.mlp_in", 1, w, w);
    block(&l, a, "enc.block0");
    for (int s = 1; s <= a->stages; s++) {
        snprintf(p, sizeof p, "enc.down%d", s);
        add(&l, p, "conv", SV_LAYER_DOWN, w, w);
        snprintf(p, sizeof p, "enc.block%d", s);
        block(&l, a, p);
    }
    mlp(&l, "enc.mlp_out", w, w, w);
    /* decoder: MLP(w, w, w), Block, (Up, Block, Occ) x stages, MLP(w, w, 1) */
    mlp(&l, "dec.mlp_in", w, w, w);
    block(&l, a, "dec.block0");
    for (int s = 1; s <= a->stages; s++) {
        snprintf(p, sizeof p, "dec.up%d", s);
        add(&l, p, "conv", SV_LAYER_UP, w, w);
        snprintf(p, sizeof p, "dec.block%d", s);
        block(&l, a, p);
        snprintf(p, sizeof p, "dec.occ%d", s);
        mlp(&l, p, w, w, 1);
    }
    mlp(&l, "dec.mlp_out", w, w, 1);
    return l.n;
}

size_t sv_layer_weights(const sv_layer_desc *l)
{
    size_t taps = l->kind == SV_LAYER_SCONV3 ? 27 : (l->kind == SV_LAYER_LIN ? 1 : 8);
    return taps * (size_t)l->cin * (size_t)l->cout;
}
