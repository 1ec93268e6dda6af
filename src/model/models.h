/* The models a user can name: the shipped ones (models/NAME.snc, compiled into the
 * binary) and .snc files. */
#ifndef SIRVDB_MODELS_H
#define SIRVDB_MODELS_H

#include "snc_model.h"

/* Name of the placeholder used while no trained default model ships: a randomly
 * initialised network of the default architecture (seed 1) with exported CDF tables;
 * every stage of the codec runs, but the decoded surface is not useful. */
#define SV_MODEL_PLACEHOLDER "random-1"

/* The shipped model `default` stands for (set by CMake, SIRVDB_DEFAULT_MODEL). */
const char *sv_model_default_name(void);

/* Opens a model: NULL or "default" for the default, the name of a shipped model, or
 * the path of a .snc file. A model without CDF tables gets them exported (its id then
 * names the exported file). Returns 0 or -1. */
int sv_model_open(const char *name, sv_snc_model *m);

/* The model a decoder needs for a file naming model id (its first id_len bytes): with name
 * NULL, the shipped model whose id begins so (else the default, which the decoder will then
 * refuse with both ids);
 * otherwise as sv_model_open(name). Returns 0 or -1. */
int sv_model_open_for(const char *name, const uint8_t *id, size_t id_len, sv_snc_model *m);

/* 1 if name (NULL: the default) opens the untrained placeholder. */
int sv_model_is_placeholder(const char *name);

/* Prints the shipped models' names, comma-separated, into buf (for --help). */
void sv_model_list(char *buf, size_t n);

#endif
