/* SPDX-License-Identifier: Apache-2.0 */
/*
 * access.c: named access to the tunable quantities of a parameter block, for
 * the FMU wrappers (fmu/) and the FMU model description (src/damperlab/fmu.py).
 *
 * Names understood by dl_access_get / dl_access_set:
 *   every DL_SCALAR_LIST name (F_coulomb, F_coulomb_per_Pa, gas_n, alpha0, ...);
 *   each element kind's tunables (its dl_tunable list), today
 *   K<k>, ScaleAch<k>   area gain / channel-area scale of the k-th valve
 *                       element (1-based, in element order) and
 *   leakageGap          radial clearance b (m) of the first gap element;
 *   s_rel               oil level of the first gas node: gas_V0 = (1 - s_rel) V0;
 *   gas_preload         gauge gas pressure (Pa) of the first gas node at x = 0,
 *                       gas_p0 = gas_preload + p_atm.
 * A set marks the block not finalized: call dl_params_finalize before the next
 * model evaluation.  No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int nth_kind(const dl_params *P, int kind, int n) {
  int k, c = 0;
  for (k = 0; k < P->n_elems; ++k)
    if (P->elems[k].kind == kind && ++c == n) return k;
  return -1;
}

static int first_gas(const dl_params *P) {
  int i;
  for (i = 0; i < P->n_nodes; ++i)
    if (P->nodes[i].has_gas) return i;
  return -1;
}

/* Element tunables: each kind's table of names (elements/<kind>.c), "<name><k>"
 * for the k-th element of that kind (1-based, digits without sign or leading
 * zero) when numbered, else "<name>" for the first. */
static double *locate_elem(dl_params *P, const char *name) {
  int t, j;
  for (t = 0; t < dl_kind_count(); ++t) {
    const dl_kind *K = dl_kind_at(t + 1);
    for (j = 0; j < K->n_tunables; ++j) {
      const dl_tunable *u = &K->tunables[j];
      size_t L = strlen(u->name);
      int k;
      if (strncmp(name, u->name, L) != 0) continue;
      if (u->numbered) {
        char *end;
        long n;
        if (!(name[L] >= '1' && name[L] <= '9')) continue;
        n = strtol(name + L, &end, 10);
        if (*end != 0) continue;
        k = nth_kind(P, t + 1, (int)n);
      } else {
        if (name[L] != 0) continue;
        k = nth_kind(P, t + 1, 1);
      }
      return k >= 0 ? K->spec_ptr(&P->elems[k], u->spec) : NULL;
    }
  }
  return NULL;
}

/* Locate name; returns a pointer to the stored double (or NULL) and sets *kind:
 * 0 plain value, 1 s_rel (derived), 2 gas_preload (derived). */
static double *locate(dl_params *P, const char *name, int *kind, int *node) {
  int i;
  *kind = 0;
  *node = -1;
  i = dl_scalar_index(name);
  if (i >= 0) return &P->s[i];
  if (strcmp(name, "s_rel") == 0 || strcmp(name, "gas_preload") == 0) {
    i = first_gas(P);
    if (i < 0) return NULL;
    *node = i;
    *kind = name[0] == 's' ? 1 : 2;
    return name[0] == 's' ? &P->nodes[i].gas_V0 : &P->nodes[i].gas_p0;
  }
  return locate_elem(P, name);
}

int dl_access_get(const dl_params *P, const char *name, double *value) {
  int kind, node;
  double *p;
  if (!P || !name || !value) return DL_ERR_ARG;
  p = locate((dl_params *)P, name, &kind, &node);
  if (!p) return DL_ERR_ARG;
  if (kind == 1) *value = 1.0 - P->nodes[node].gas_V0 / P->nodes[node].V0;
  else if (kind == 2) *value = P->nodes[node].gas_p0 - P->s[DL_p_atm];
  else *value = *p;
  return DL_SUCCESS;
}

int dl_access_set(dl_params *P, const char *name, double value) {
  int kind, node;
  double *p;
  if (!P || !name) return DL_ERR_ARG;
  if (!isfinite(value)) return DL_ERR_INPUT;
  p = locate(P, name, &kind, &node);
  if (!p) return DL_ERR_ARG;
  if (kind == 1) {
    if (!(value > 0.0 && value < 1.0)) return DL_ERR_PARAM;
    *p = (1.0 - value) * P->nodes[node].V0;
  } else if (kind == 2) {
    *p = value + P->s[DL_p_atm];
  } else {
    *p = value;
  }
  P->finalized = 0;
  return DL_SUCCESS;
}

int dl_access_exists(const dl_params *P, const char *name) {
  double v;
  return dl_access_get(P, name, &v) == DL_SUCCESS;
}

/* Right-hand side with the analytic Jacobian df/dy and the input
 * sensitivities df/dx, df/dv (any of J, fx, fv may be NULL). */
int dl_model_sensitivities(const dl_params *P, double x, double v, double a, const double *y,
                           double *ydot, dl_point *out, double *J, double *fx, double *fv) {
  if (!P || !P->finalized || !y || !ydot) return DL_ERR_ARG;
  return dl_model_eval(P, x, v, a, y, ydot, out, J, fx, fv, NULL);
}

/* Reference oil mass of node i (kg, at x = 0, equilibrium) of a finalized block. */
double dl_node_reference_mass(const dl_params *P, int i) {
  if (!P || !P->finalized || i < 0 || i >= P->n_nodes) return 0.0;
  return P->m_ref[i];
}
