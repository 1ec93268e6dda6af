/* The models a user can name: the built-in default and .snc files. */
#ifndef SIRVDB_MODELS_H
#define SIRVDB_MODELS_H

#include "snc_model.h"

/* Name of the built-in model. Until trained models ship (the training issue) it is a
 * randomly initialised network of the default architecture (seed 1) with exported CDF
 * tables: every stage of the codec runs, but the decoded surface is not yet useful. */
#define SV_MODEL_BUILTIN "random-1"

/* Opens a model: NULL, "default" or SV_MODEL_BUILTIN for the built-in one, otherwise
 * the path of a .snc file. A model without CDF tables gets them exported (its id then
 * names the exported file, as `sirvdb model --export` would write it). Returns 0 or -1. */
int sv_model_open(const char *name, sv_snc_model *m);

/* 1 if the built-in model is still the untrained placeholder. */
int sv_model_builtin_is_placeholder(void);

#endif
