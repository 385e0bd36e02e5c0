/* SPDX-License-Identifier: Apache-2.0 */
/*
 * params.c: the flat parameter block: defaults, setters, validation, the
 * oil properties derived from temperature, and text serialization.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define X_NAME(name, unit, def, desc) #name,
#define X_UNIT(name, unit, def, desc) unit,
#define X_DEF(name, unit, def, desc) def,
#define X_DESC(name, unit, def, desc) desc,
static const char *const scalar_names[] = {DL_SCALAR_LIST(X_NAME)};
static const char *const scalar_units[] = {DL_SCALAR_LIST(X_UNIT)};
static const double scalar_defaults[] = {DL_SCALAR_LIST(X_DEF)};
static const char *const scalar_descs[] = {DL_SCALAR_LIST(X_DESC)};

const char *dl_version(void) { return DL_VERSION; }

const char *dl_error_name(int rc) {
  switch (rc) {
  case DL_SUCCESS: return "DL_SUCCESS";
  case DL_ERR_ARG: return "DL_ERR_ARG (bad argument)";
  case DL_ERR_PARAM: return "DL_ERR_PARAM (impossible parameter)";
  case DL_ERR_INPUT: return "DL_ERR_INPUT (NaN/inf input or stroke beyond the end stops)";
  case DL_ERR_STEP: return "DL_ERR_STEP (step size underflow)";
  case DL_ERR_SINGULAR: return "DL_ERR_SINGULAR (singular iteration matrix)";
  case DL_ERR_STATE: return "DL_ERR_STATE (call out of order)";
  case DL_ERR_PARSE: return "DL_ERR_PARSE (bad parameter text)";
  default: return "unknown";
  }
}
int dl_scalar_count(void) { return DL_NSCALAR; }
const char *dl_scalar_name(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_names[i] : NULL; }
const char *dl_scalar_unit(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_units[i] : NULL; }
const char *dl_scalar_description(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_descs[i] : NULL; }
double dl_scalar_default(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_defaults[i] : NAN; }
int dl_max_nodes(void) { return DL_MAX_NODES; }
int dl_max_elems(void) { return DL_MAX_ELEMS; }
int dl_max_table(void) { return DL_MAX_TABLE; }
int dl_max_states(void) { return DL_MAX_STATES; }
double dl_min_temperature(void) { return DL_T_MIN_K; }
double dl_max_temperature(void) { return DL_T_MAX_K; }
size_t dl_params_sizeof(void) { return sizeof(dl_params); }
size_t dl_solver_sizeof(void) { return sizeof(dl_solver); }
size_t dl_point_sizeof(void) { return sizeof(dl_point); }
size_t dl_outputs_sizeof(void) { return sizeof(dl_outputs); }
int dl_params_node_count(const dl_params *P) { return P ? P->n_nodes : DL_ERR_ARG; }
int dl_params_is_finalized(const dl_params *P) { return P ? P->finalized : 0; }
int dl_params_is_thermal(const dl_params *P) { return (P && P->finalized) ? P->thermal : 0; }
double dl_params_oil_beta(const dl_params *P) { return (P && P->finalized) ? P->beta : NAN; }

/* T_ambient enters only the heat balance of the model, read at each evaluation;
 * finalize derives nothing from it, so a finalized block stays finalized. */
int dl_params_set_ambient(dl_params *P, double T_ambient) {
  if (!P || !isfinite(T_ambient)) return DL_ERR_ARG;
  P->s[DL_T_ambient] = T_ambient;
  return DL_SUCCESS;
}
int dl_params_elem_count(const dl_params *P) { return P ? P->n_elems : DL_ERR_ARG; }

int dl_scalar_index(const char *name) {
  int i;
  if (!name) return DL_ERR_ARG;
  for (i = 0; i < DL_NSCALAR; ++i)
    if (strcmp(name, scalar_names[i]) == 0) return i;
  return DL_ERR_ARG;
}

int dl_params_init(dl_params *P) {
  int i;
  if (!P) return DL_ERR_ARG;
  memset(P, 0, sizeof(*P));
  for (i = 0; i < DL_NSCALAR; ++i) P->s[i] = scalar_defaults[i];
  return DL_SUCCESS;
}

int dl_params_set(dl_params *P, int i, double value) {
  if (!P || i < 0 || i >= DL_NSCALAR || !isfinite(value)) return DL_ERR_ARG;
  P->s[i] = value;
  P->finalized = 0;
  return DL_SUCCESS;
}

double dl_params_get(const dl_params *P, int i) {
  if (!P || i < 0 || i >= DL_NSCALAR) return NAN;
  return P->s[i];
}

int dl_params_add_node(dl_params *P, double V0, double dVdx, double c_wall, int has_gas,
                       double gas_V0, double gas_p0) {
  dl_node *nd;
  if (!P || P->n_nodes >= DL_MAX_NODES) return DL_ERR_ARG;
  nd = &P->nodes[P->n_nodes];
  nd->V0 = V0;
  nd->dVdx = dVdx;
  nd->c_wall = c_wall;
  nd->has_gas = has_gas ? 1 : 0;
  nd->gas_V0 = gas_V0;
  nd->gas_p0 = gas_p0;
  P->finalized = 0;
  return P->n_nodes++;
}

static int fail(char *msg, size_t len, const char *text) {
  if (msg && len) {
    strncpy(msg, text, len - 1);
    msg[len - 1] = 0;
  }
  return DL_ERR_PARAM;
}

int dl_params_finalize(dl_params *P, char *msg, size_t len) {
  char buf[256];
  int i, k;
  double *s;
  if (!P) return DL_ERR_ARG;
  s = P->s;
  P->finalized = 0;
  for (i = 0; i < DL_NSCALAR; ++i)
    if (!isfinite(s[i])) {
      snprintf(buf, sizeof buf, "scalar %s is not finite", scalar_names[i]);
      return fail(msg, len, buf);
    }
  if (P->n_nodes < 1) return fail(msg, len, "the network has no nodes");
  if (!(s[DL_p_atm] > s[DL_p_vap] && s[DL_p_vap] > 0)) return fail(msg, len, "need p_atm > p_vap > 0");
  if (!(s[DL_rho_ref] > 0 && s[DL_beta_ref] > 0)) return fail(msg, len, "density and bulk modulus must be positive");
  if (!(s[DL_alpha0] > 1e-12 && s[DL_alpha0] < 0.5)) return fail(msg, len, "alpha0 (entrained gas fraction) must be in (0, 0.5)");
  if (!(s[DL_nu1] > 0 && s[DL_nu2] > 0 && s[DL_T1] > 0 && s[DL_T2] > 0 && s[DL_T1] != s[DL_T2]))
    return fail(msg, len, "two distinct positive viscosity points are needed");
  if (!(s[DL_T_oil] > 0 && s[DL_T_gas_fill] > 0)) return fail(msg, len, "temperatures must be positive (kelvin)");
  if (!(s[DL_gas_n] >= 1.0 && s[DL_gas_n] <= 1.7)) return fail(msg, len, "gas_n must be in [1, 1.7]");
  if (!(s[DL_x_min] < s[DL_x_max])) return fail(msg, len, "x_min must be below x_max");
  if (s[DL_F_coulomb] < 0 || s[DL_k_presliding] < 0 || s[DL_c_presliding] < 0 || s[DL_c_viscous] < 0 || s[DL_v_eps] <= 0)
    return fail(msg, len, "friction constants must be non-negative (v_eps positive)");

  if (s[DL_F_coulomb_per_Pa] < 0) return fail(msg, len, "F_coulomb_per_Pa must be non-negative");
  if (!(s[DL_friction_node] == floor(s[DL_friction_node]) && s[DL_friction_node] >= -1 &&
        s[DL_friction_node] < P->n_nodes)) {
    snprintf(buf, sizeof buf, "friction_node = %g must be -1 or a node index below %d", s[DL_friction_node],
             P->n_nodes);
    return fail(msg, len, buf);
  }
  if (s[DL_F_coulomb_per_Pa] > 0 && s[DL_friction_node] >= 0 && !(s[DL_F_coulomb] > 0))
    return fail(msg, len, "F_coulomb_per_Pa > 0 needs F_coulomb > 0 (the presliding deflection F_c/k_presliding must stay positive)");
  /* the pressure term only where it acts: with it off the step is today's */
  P->fric_node = (s[DL_F_coulomb_per_Pa] > 0 && s[DL_friction_node] >= 0 && s[DL_F_coulomb] > 0 &&
                  s[DL_k_presliding] > 0)
                     ? (int)s[DL_friction_node]
                     : -1;

  if (s[DL_C_thermal] < 0 || s[DL_hA_thermal] < 0 || !(s[DL_T_ambient] > 0))
    return fail(msg, len, "thermal model: C_thermal and hA_thermal must be >= 0, T_ambient > 0 K");
  if (!(s[DL_thermal_mode] == 0 || s[DL_thermal_mode] == 1 || s[DL_thermal_mode] == 2)) {
    snprintf(buf, sizeof buf, "thermal_mode = %g must be 0 (fixed), 1 (self-heating) or 2 (measured)", s[DL_thermal_mode]);
    return fail(msg, len, buf);
  }
  if (s[DL_thermal_mode] == 1 && !(s[DL_C_thermal] > 0))
    return fail(msg, len, "thermal_mode 1 (self-heating) needs C_thermal > 0");
  if (!(s[DL_T_lag_s] >= 0)) return fail(msg, len, "T_lag_s must be non-negative");
  if (s[DL_thermal_mode] == 2)
    P->T_mode = s[DL_T_lag_s] > 0 ? 2 : 3;
  else
    P->T_mode = s[DL_C_thermal] > 0 ? 1 : 0;
  P->thermal = P->T_mode == 1 || P->T_mode == 2;

  /* oil properties at T_oil, and at T_stated, the reference of the stated
   * laminar-blend pressures (dl_oil_at's dp_scale; the valves' dp_tr) */
  dl_oil_props(P, s[DL_T_oil], &P->rho0, &P->beta, &P->nu);
  if (!(P->nu > 0 && isfinite(P->nu))) return fail(msg, len, "viscosity law gives a non-positive viscosity");
  P->mu = P->rho0 * P->nu;
  if (!(s[DL_T_stated] == 0.0 || dl_T_ok(s[DL_T_stated]))) {
    snprintf(buf, sizeof buf, "T_stated must be 0 (T_oil) or a temperature in (%g, %g) K", DL_T_MIN_K, DL_T_MAX_K);
    return fail(msg, len, buf);
  }
  {
    double beta_st;
    dl_oil_props(P, s[DL_T_stated] > 0.0 ? s[DL_T_stated] : s[DL_T_oil], &P->rho_st, &beta_st, &P->nu_st);
    if (!(P->nu_st > 0 && isfinite(P->nu_st))) return fail(msg, len, "viscosity law gives a non-positive viscosity at T_stated");
  }
  dl_oil_at(P, s[DL_T_oil], &P->oil);

  /* nodes */
  {
    double p_ref = s[DL_p_atm];
    int have_gas = 0;
    for (i = 0; i < P->n_nodes; ++i) {
      dl_node *nd = &P->nodes[i];
      double vmin = nd->V0 + nd->dVdx * (nd->dVdx > 0 ? s[DL_x_min] : s[DL_x_max]);
      if (!(nd->V0 > 0) || !(vmin > 0)) {
        snprintf(buf, sizeof buf, "node %d: volume %.6g m3 is not positive over the stroke", i, vmin);
        return fail(msg, len, buf);
      }
      if (nd->c_wall < 0) {
        snprintf(buf, sizeof buf, "node %d: negative wall compliance", i);
        return fail(msg, len, buf);
      }
      if (nd->has_gas) {
        if (!(nd->gas_V0 > 0 && nd->gas_V0 < nd->V0)) {
          snprintf(buf, sizeof buf, "node %d: gas volume must be in (0, node volume)", i);
          return fail(msg, len, buf);
        }
        if (!(nd->gas_p0 > s[DL_p_vap])) {
          snprintf(buf, sizeof buf, "node %d: gas pressure too low", i);
          return fail(msg, len, buf);
        }
        /* isochoric temperature correction of the stated preload */
        {
          double p0T = nd->gas_p0 * s[DL_T_oil] / s[DL_T_gas_fill];
          P->gas_C[i] = p0T * pow(nd->gas_V0, s[DL_gas_n]);
          if (!have_gas) {
            p_ref = p0T;
            have_gas = 1;
          }
        }
      } else {
        P->gas_C[i] = 0.0;
      }
    }
    P->m_total = 0.0;
    for (i = 0; i < P->n_nodes; ++i) {
      const dl_node *nd = &P->nodes[i];
      /* a gas node at its (temperature-corrected) preload, a liquid node at p_ref */
      if (nd->has_gas)
        P->m_ref[i] = dl_node_mass_of(P, &P->oil, i, nd->gas_p0 * s[DL_T_oil] / s[DL_T_gas_fill], nd->V0, nd->gas_V0);
      else
        P->m_ref[i] = dl_node_mass_of(P, &P->oil, i, p_ref, nd->V0, 0.0);
      P->m_total += P->m_ref[i];
    }
  }

  /* elements */
  for (k = 0; k < P->n_elems; ++k) {
    dl_elem *e = &P->elems[k];
    if (e->from < 0 || e->from >= P->n_nodes || e->to < 0 || e->to >= P->n_nodes || e->from == e->to) {
      snprintf(buf, sizeof buf, "element %d: bad node indices %d -> %d", k, e->from, e->to);
      return fail(msg, len, buf);
    }
    if (!dl_kind_at(e->kind)) {
      snprintf(buf, sizeof buf, "element %d: unknown kind %d", k, e->kind);
      return fail(msg, len, buf);
    }
    if (dl_kind_at(e->kind)->check(P, e, k, buf, sizeof buf)) return fail(msg, len, buf);
  }
  P->n_force = 0;
  for (k = 0; k < P->n_elems; ++k)
    if (dl_kind_at(P->elems[k].kind)->exerts_force) P->force_elems[P->n_force++] = k;
  P->finalized = 1;
  P->serial++;
  if (msg && len) msg[0] = 0;
  return DL_SUCCESS;
}

/* ---- text serialization ---------------------------------------------- */

int dl_params_to_text(const dl_params *P, char *buf, size_t len) {
  size_t pos = 0;
  int i, k, j;
#define OUT(...) \
  do { \
    int w = snprintf(buf ? buf + pos : NULL, buf && pos < len ? len - pos : 0, __VA_ARGS__); \
    if (w < 0) return DL_ERR_ARG; \
    pos += (size_t)w; \
  } while (0)
  if (!P) return DL_ERR_ARG;
  OUT("damperlab-params 1\n");
  for (i = 0; i < DL_NSCALAR; ++i) OUT("scalar %s %.17g\n", scalar_names[i], P->s[i]);
  for (i = 0; i < P->n_nodes; ++i) {
    const dl_node *nd = &P->nodes[i];
    OUT("node %.17g %.17g %.17g %d %.17g %.17g\n", nd->V0, nd->dVdx, nd->c_wall, nd->has_gas,
        nd->gas_V0, nd->gas_p0);
  }
  /* an element: "<kind> from to <spec values> [n_table dp y ...]" */
  for (k = 0; k < P->n_elems; ++k) {
    const dl_elem *e = &P->elems[k];
    const dl_kind *K = dl_kind_at(e->kind);
    OUT("%s %d %d", K->name, e->from, e->to);
    for (j = 0; j < K->n_spec; ++j) OUT(" %.17g", *K->spec_ptr((dl_elem *)e, j));
    if (K->has_table) {
      const double *dp, *y;
      int n = K->table(e, &dp, &y);
      OUT(" %d", n);
      for (j = 0; j < n; ++j) OUT(" %.17g %.17g", dp[j], y[j]);
    }
    OUT("\n");
  }
  OUT("end\n");
#undef OUT
  return (int)pos; /* characters needed (excluding NUL); truncated when >= len */
}

static const char *skip_ws(const char *p) {
  while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') ++p;
  return p;
}

static int read_word(const char **pp, char *w, size_t n) {
  const char *p = skip_ws(*pp);
  size_t i = 0;
  while (*p && *p != ' ' && *p != '\t' && *p != '\r' && *p != '\n') {
    if (i + 1 < n) w[i++] = *p;
    ++p;
  }
  w[i] = 0;
  *pp = p;
  return i > 0;
}

static int read_num(const char **pp, double *v) {
  char w[64], *end;
  if (!read_word(pp, w, sizeof w)) return 0;
  *v = strtod(w, &end);
  return *end == 0;
}

int dl_params_from_text(dl_params *P, const char *text, char *msg, size_t len) {
  const char *p = text;
  char w[64];
  double d[2 + DL_ELEM_SPEC_MAX];
  int i, kind;
  if (!P || !text) return DL_ERR_ARG;
  dl_params_init(P);
  if (!read_word(&p, w, sizeof w) || strcmp(w, "damperlab-params") != 0 || !read_num(&p, d) || d[0] != 1.0) {
    fail(msg, len, "not a damperlab-params 1 text");
    return DL_ERR_PARSE;
  }
  while (read_word(&p, w, sizeof w)) {
    if (strcmp(w, "end") == 0) break;
    if (strcmp(w, "scalar") == 0) {
      char name[64];
      int idx;
      if (!read_word(&p, name, sizeof name) || !read_num(&p, d)) {
        fail(msg, len, "bad scalar line");
        return DL_ERR_PARSE;
      }
      idx = dl_scalar_index(name);
      if (idx < 0) {
        fail(msg, len, "unknown scalar name");
        return DL_ERR_PARSE;
      }
      P->s[idx] = d[0];
    } else if (strcmp(w, "node") == 0) {
      for (i = 0; i < 6; ++i)
        if (!read_num(&p, &d[i])) {
          fail(msg, len, "bad node line");
          return DL_ERR_PARSE;
        }
      if (dl_params_add_node(P, d[0], d[1], d[2], (int)d[3], d[4], d[5]) < 0) {
        fail(msg, len, "too many nodes");
        return DL_ERR_PARSE;
      }
    } else if ((kind = dl_kind_index(w)) > 0) {
      double dp[DL_MAX_TABLE], yy[DL_MAX_TABLE];
      const dl_kind *K = dl_kind_at(kind);
      int n = 0, rc;
      char what[96];
      for (i = 0; i < 2 + K->n_spec; ++i)
        if (!read_num(&p, &d[i])) {
          snprintf(what, sizeof what, "bad %s line", K->name);
          fail(msg, len, what);
          return DL_ERR_PARSE;
        }
      if (K->has_table) {
        double dn;
        if (!read_num(&p, &dn)) {
          snprintf(what, sizeof what, "bad %s line", K->name);
          fail(msg, len, what);
          return DL_ERR_PARSE;
        }
        n = (int)dn;
        if (n < 0 || n > DL_MAX_TABLE) {
          snprintf(what, sizeof what, "%s table too long", K->name);
          fail(msg, len, what);
          return DL_ERR_PARSE;
        }
        for (i = 0; i < n; ++i)
          if (!read_num(&p, &dp[i]) || !read_num(&p, &yy[i])) {
            snprintf(what, sizeof what, "bad %s table", K->name);
            fail(msg, len, what);
            return DL_ERR_PARSE;
          }
      }
      rc = dl_params_add_element(P, (int)d[0], (int)d[1], kind, d + 2, n, dp, yy);
      if (rc < 0) {
        fail(msg, len, "too many elements");
        return DL_ERR_PARSE;
      }
    } else {
      fail(msg, len, "unknown line in parameter text");
      return DL_ERR_PARSE;
    }
  }
  return dl_params_finalize(P, msg, len);
}
