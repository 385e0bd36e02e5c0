/* SPDX-License-Identifier: Apache-2.0 */
/*
 * elements.c: the table of flow-element kinds and the generic element calls.
 * Each kind lives in its own file, core/src/elements/<kind>.c, which defines
 * one static dl_kind record kind_<kind> (internal.h); this file includes the
 * kind files (one translation unit: the compiled sources stay the .c files
 * directly in core/src) and lists their records in the kind table.  A row's position
 * is the kind's tag (1-based): the model dispatches the flow law through the
 * table by tag, the text form and Python name the kind.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---- the kind table: one row per kind, in tag order ---- */
#include "elements/valve.c"  /* tag 1, DL_ELEM_VALVE */
#include "elements/gap.c"    /* tag 2, DL_ELEM_GAP */
#include "elements/linear.c" /* tag 3, test kind: laminar resistance */
#include "elements/needle.c" /* tag 4, needle bleed (low-speed adjuster) */
#include "elements/poppet.c" /* tag 5, spring-loaded poppet (high-speed adjuster) */
#include "elements/check.c"  /* tag 6, one-way check valve */

static const dl_kind *const kinds[] = {
    &kind_valve,
    &kind_gap,
    &kind_linear,
    &kind_needle,
    &kind_poppet,
    &kind_check,
};
#define NKINDS ((int)(sizeof kinds / sizeof kinds[0]))

const dl_kind *const *dl_kind_table(void) { return kinds; }

const dl_kind *dl_kind_at(int kind) { return (kind >= 1 && kind <= NKINDS) ? kinds[kind - 1] : NULL; }

int dl_kind_count(void) { return NKINDS; }

const char *dl_kind_name(int kind) {
  const dl_kind *K = dl_kind_at(kind);
  return K ? K->name : NULL;
}

int dl_kind_index(const char *name) {
  int i;
  if (!name) return DL_ERR_ARG;
  for (i = 0; i < NKINDS; ++i)
    if (strcmp(name, kinds[i]->name) == 0) return i + 1;
  return DL_ERR_ARG;
}

int dl_kind_param_count(int kind) {
  const dl_kind *K = dl_kind_at(kind);
  return K ? K->n_spec : DL_ERR_ARG;
}

const char *dl_kind_param_name(int kind, int i) {
  const dl_kind *K = dl_kind_at(kind);
  return (K && i >= 0 && i < K->n_spec) ? K->spec_names[i] : NULL;
}

const char *dl_kind_param_unit(int kind, int i) {
  const dl_kind *K = dl_kind_at(kind);
  return (K && i >= 0 && i < K->n_spec) ? K->spec_units[i] : NULL;
}

int dl_kind_has_table(int kind) {
  const dl_kind *K = dl_kind_at(kind);
  return K ? K->has_table : DL_ERR_ARG;
}

int dl_kind_store_spec(const dl_kind *K, dl_elem *e, const double *spec) {
  int i;
  for (i = 0; i < K->n_spec; ++i) *K->spec_ptr(e, i) = spec[i];
  return DL_SUCCESS;
}

/* spec storage of a kind without a struct of its own: u.spec[i] */
double *dl_kind_plain_spec(dl_elem *e, int i) {
  return (i >= 0 && i < DL_ELEM_SPEC_MAX) ? &e->u.spec[i] : NULL;
}

int dl_params_add_element(dl_params *P, int from, int to, int kind, const double *spec,
                          int n_table, const double *dp, const double *y) {
  const dl_kind *K = dl_kind_at(kind);
  dl_elem *e;
  int rc;
  if (!P || !K || P->n_elems >= DL_MAX_ELEMS || (K->n_spec > 0 && !spec)) return DL_ERR_ARG;
  if (!K->has_table && n_table != 0) return DL_ERR_ARG;
  e = &P->elems[P->n_elems];
  memset(e, 0, sizeof(*e));
  e->kind = kind;
  e->from = from;
  e->to = to;
  rc = K->init ? K->init(e, spec, n_table, dp, y) : dl_kind_store_spec(K, e, spec);
  if (rc) {
    memset(e, 0, sizeof(*e));
    return rc;
  }
  P->finalized = 0;
  return P->n_elems++;
}

int dl_params_add_valve(dl_params *P, int from, int to, double Cd, double A_bleed,
                        double D_seat, double A_channel, double K, double scale_channel,
                        double y_max, double d_h, int n_table, const double *dp,
                        const double *y) {
  const double spec[] = {Cd, A_bleed, D_seat, A_channel, K, scale_channel, y_max, d_h};
  return dl_params_add_element(P, from, to, DL_ELEM_VALVE, spec, n_table, dp, y);
}

int dl_params_add_gap(dl_params *P, int from, int to, double D, double b, double l,
                      double wall_sign) {
  const double spec[] = {D, b, l, wall_sign};
  return dl_params_add_element(P, from, to, DL_ELEM_GAP, spec, 0, NULL, NULL);
}

int dl_element_kind(const dl_params *P, int k) {
  if (!P || k < 0 || k >= P->n_elems) return DL_ERR_ARG;
  return P->elems[k].kind;
}

int dl_element_get_spec(const dl_params *P, int k, double *spec) {
  const dl_kind *K;
  int i;
  if (!P || !spec || k < 0 || k >= P->n_elems) return DL_ERR_ARG;
  K = dl_kind_at(P->elems[k].kind);
  for (i = 0; i < K->n_spec; ++i) spec[i] = *K->spec_ptr((dl_elem *)&P->elems[k], i);
  return K->n_spec;
}
