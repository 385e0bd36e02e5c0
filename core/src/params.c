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
int dl_scalar_count(void) { return DL_NSCALAR; }
const char *dl_scalar_name(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_names[i] : NULL; }
const char *dl_scalar_unit(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_units[i] : NULL; }
const char *dl_scalar_description(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_descs[i] : NULL; }
double dl_scalar_default(int i) { return (i >= 0 && i < DL_NSCALAR) ? scalar_defaults[i] : NAN; }
size_t dl_params_sizeof(void) { return sizeof(dl_params); }
size_t dl_solver_sizeof(void) { return sizeof(dl_solver); }
size_t dl_point_sizeof(void) { return sizeof(dl_point); }
size_t dl_outputs_sizeof(void) { return sizeof(dl_outputs); }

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
  nd->V0 = V0; nd->dVdx = dVdx; nd->c_wall = c_wall;
  nd->has_gas = has_gas ? 1 : 0; nd->gas_V0 = gas_V0; nd->gas_p0 = gas_p0;
  P->finalized = 0;
  return P->n_nodes++;
}

int dl_params_add_valve(dl_params *P, int from, int to, double Cd, double A_bleed,
                        double D_seat, double A_channel, double K, double scale_channel,
                        double y_max, double d_h, int n_table, const double *dp,
                        const double *y) {
  dl_elem *e;
  int i;
  if (!P || P->n_elems >= DL_MAX_ELEMS || n_table < 0 || n_table > DL_MAX_TABLE) return DL_ERR_ARG;
  if (n_table > 0 && (!dp || !y)) return DL_ERR_ARG;
  e = &P->elems[P->n_elems];
  memset(e, 0, sizeof(*e));
  e->kind = DL_ELEM_VALVE; e->from = from; e->to = to;
  e->Cd = Cd; e->A_bleed = A_bleed; e->D_seat = D_seat; e->A_channel = A_channel;
  e->K = K; e->scale_channel = scale_channel; e->y_max = y_max; e->d_h = d_h;
  e->n_table = n_table;
  for (i = 0; i < n_table; ++i) { e->dp_table[i] = dp[i]; e->y_table[i] = y[i]; }
  P->finalized = 0;
  return P->n_elems++;
}

int dl_params_add_gap(dl_params *P, int from, int to, double D, double b, double l,
                      double wall_sign) {
  dl_elem *e;
  if (!P || P->n_elems >= DL_MAX_ELEMS) return DL_ERR_ARG;
  e = &P->elems[P->n_elems];
  memset(e, 0, sizeof(*e));
  e->kind = DL_ELEM_GAP; e->from = from; e->to = to;
  e->D = D; e->b = b; e->l = l; e->wall_sign = wall_sign;
  P->finalized = 0;
  return P->n_elems++;
}

static int fail(char *msg, size_t len, const char *text) {
  if (msg && len) { strncpy(msg, text, len - 1); msg[len - 1] = 0; }
  return DL_ERR_PARAM;
}

/* Walther / ASTM D341 viscosity law through two points:
 *   log10(log10(nu_cSt + 0.7)) = A - B log10(T). */
static double walther_nu(double nu1, double T1, double nu2, double T2, double T) {
  double w1 = log10(log10(nu1 * 1e6 + 0.7)), w2 = log10(log10(nu2 * 1e6 + 0.7));
  double B = (w1 - w2) / (log10(T2) - log10(T1));
  double A = w1 + B * log10(T1);
  return (pow(10.0, pow(10.0, A - B * log10(T))) - 0.7) * 1e-6;
}

/* Oil density, bulk modulus and kinematic viscosity at temperature T:
 *   rho0 = rho_ref / (1 + alpha_T (T - T_ref)),  beta = beta_ref + dbeta/dT (T - T_ref),
 *   nu from Walther (ASTM D341) through the two viscosity points. */
static void oil_props(const dl_params *P, double T, double *rho0, double *beta, double *nu) {
  const double *s = P->s;
  double dT = T - s[DL_T_ref];
  *rho0 = s[DL_rho_ref] / (1.0 + s[DL_thermal_expansion] * dT);
  *beta = s[DL_beta_ref] + s[DL_beta_dT] * dT;
  if (*beta < 1e8) *beta = 1e8;
  *nu = walther_nu(s[DL_nu1], s[DL_T1], s[DL_nu2], s[DL_T2], T);
}

/* The property set of the model at oil temperature T (dl_oil):
 *   v(p) = va - vb p + vc/(p - p_vap) with va = (1 + p_atm/beta)/rho0, vb = 1/(rho0 beta),
 *   vc = alpha0/((1 - alpha0) rho0) (p_atm - p_vap); mu = rho0 nu;
 *   dp_tr scales with rho nu^2 (the laminar blend) and the gas constant with T. */
void dl_oil_at(const dl_params *P, double T, dl_oil *o) {
  const double *s = P->s;
  double rho0, beta, nu;
  oil_props(P, T, &rho0, &beta, &nu);
  o->vb = 1.0 / (rho0 * beta);
  o->va = (1.0 + s[DL_p_atm] / beta) / rho0;
  o->vc = s[DL_alpha0] / ((1.0 - s[DL_alpha0]) * rho0) * (s[DL_p_atm] - s[DL_p_vap]);
  o->mu = rho0 * nu;
  o->dp_scale = (rho0 * nu * nu) / (P->rho0 * P->nu * P->nu);
  o->gas_scale = T / s[DL_T_oil];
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

  if (s[DL_C_thermal] < 0 || s[DL_hA_thermal] < 0 || !(s[DL_T_ambient] > 0))
    return fail(msg, len, "thermal model: C_thermal and hA_thermal must be >= 0, T_ambient > 0 K");
  P->thermal = s[DL_C_thermal] > 0;

  /* oil properties at T_oil, the reference of dl_oil_at */
  oil_props(P, s[DL_T_oil], &P->rho0, &P->beta, &P->nu);
  if (!(P->nu > 0 && isfinite(P->nu))) return fail(msg, len, "viscosity law gives a non-positive viscosity");
  P->mu = P->rho0 * P->nu;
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
      if (nd->c_wall < 0) { snprintf(buf, sizeof buf, "node %d: negative wall compliance", i); return fail(msg, len, buf); }
      if (nd->has_gas) {
        if (!(nd->gas_V0 > 0 && nd->gas_V0 < nd->V0)) {
          snprintf(buf, sizeof buf, "node %d: gas volume must be in (0, node volume)", i);
          return fail(msg, len, buf);
        }
        if (!(nd->gas_p0 > s[DL_p_vap])) { snprintf(buf, sizeof buf, "node %d: gas pressure too low", i); return fail(msg, len, buf); }
        /* isochoric temperature correction of the stated preload */
        {
          double p0T = nd->gas_p0 * s[DL_T_oil] / s[DL_T_gas_fill];
          P->gas_C[i] = p0T * pow(nd->gas_V0, s[DL_gas_n]);
          if (!have_gas) { p_ref = p0T; have_gas = 1; }
        }
      } else {
        P->gas_C[i] = 0.0;
      }
    }
    P->m_total = 0.0;
    for (i = 0; i < P->n_nodes; ++i) {
      dl_node *nd = &P->nodes[i];
      double vs = dl_spec_volume(P, &P->oil, p_ref);
      if (nd->has_gas) {
        double pT = nd->gas_p0 * s[DL_T_oil] / s[DL_T_gas_fill];
        P->m_ref[i] = (nd->V0 - nd->gas_V0) / dl_spec_volume(P, &P->oil, pT);
      } else {
        P->m_ref[i] = (nd->V0 + nd->V0 * nd->c_wall * (p_ref - s[DL_p_atm])) / vs;
      }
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
    if (e->kind == DL_ELEM_VALVE) {
      if (!(e->Cd > 0 && e->K > 0 && e->A_bleed >= 0 && e->D_seat >= 0 && e->d_h > 0)) {
        snprintf(buf, sizeof buf, "valve %d: Cd, K, d_h must be positive, areas non-negative", k);
        return fail(msg, len, buf);
      }
      if (e->A_channel < 0 || (e->A_channel > 0 && !(e->scale_channel > 0))) {
        snprintf(buf, sizeof buf, "valve %d: channel area and its scale must be positive", k);
        return fail(msg, len, buf);
      }
      for (i = 0; i < e->n_table; ++i) {
        if (!(e->y_table[i] >= 0) || (i > 0 && !(e->dp_table[i] > e->dp_table[i - 1])) ||
            (i == 0 && e->dp_table[0] != 0.0)) {
          snprintf(buf, sizeof buf, "valve %d: lift table must start at dp=0 and increase (row %d)", k, i);
          return fail(msg, len, buf);
        }
      }
      /* segment slopes, so that an evaluation interpolates without a division */
      for (i = 0; i + 1 < e->n_table; ++i)
        e->s_table[i] = (e->y_table[i + 1] - e->y_table[i]) / (e->dp_table[i + 1] - e->dp_table[i]);
      /* laminar-turbulent blend pressure from the transition Reynolds number:
       *   dp_tr = rho/2 (Re_tr nu / (Cd d_h))^2 */
      {
        double u = s[DL_re_transition] * P->nu / (e->Cd * e->d_h);
        e->dp_tr = 0.5 * P->rho0 * u * u;
        if (e->dp_tr < 1.0) e->dp_tr = 1.0;
      }
    } else if (e->kind == DL_ELEM_GAP) {
      if (!(e->D > 0 && e->b > 0 && e->l > 0)) {
        snprintf(buf, sizeof buf, "gap %d: diameter, gap and length must be positive", k);
        return fail(msg, len, buf);
      }
    } else {
      snprintf(buf, sizeof buf, "element %d: unknown kind %d", k, e->kind);
      return fail(msg, len, buf);
    }
  }
  P->finalized = 1;
  P->serial++;
  if (msg && len) msg[0] = 0;
  return DL_SUCCESS;
}

/* ---- text serialization ---------------------------------------------- */

int dl_params_to_text(const dl_params *P, char *buf, size_t len) {
  size_t pos = 0;
  int i, k, j;
#define OUT(...)                                                              \
  do {                                                                        \
    int w = snprintf(buf ? buf + pos : NULL, buf && pos < len ? len - pos : 0, __VA_ARGS__); \
    if (w < 0) return DL_ERR_ARG;                                             \
    pos += (size_t)w;                                                         \
  } while (0)
  if (!P) return DL_ERR_ARG;
  OUT("damperlab-params 1\n");
  for (i = 0; i < DL_NSCALAR; ++i) OUT("scalar %s %.17g\n", scalar_names[i], P->s[i]);
  for (i = 0; i < P->n_nodes; ++i) {
    const dl_node *nd = &P->nodes[i];
    OUT("node %.17g %.17g %.17g %d %.17g %.17g\n", nd->V0, nd->dVdx, nd->c_wall, nd->has_gas,
        nd->gas_V0, nd->gas_p0);
  }
  for (k = 0; k < P->n_elems; ++k) {
    const dl_elem *e = &P->elems[k];
    if (e->kind == DL_ELEM_VALVE) {
      OUT("valve %d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d", e->from, e->to, e->Cd,
          e->A_bleed, e->D_seat, e->A_channel, e->K, e->scale_channel, e->y_max, e->d_h, e->n_table);
      for (j = 0; j < e->n_table; ++j) OUT(" %.17g %.17g", e->dp_table[j], e->y_table[j]);
      OUT("\n");
    } else {
      OUT("gap %d %d %.17g %.17g %.17g %.17g\n", e->from, e->to, e->D, e->b, e->l, e->wall_sign);
    }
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
  double d[12];
  int i;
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
      if (!read_word(&p, name, sizeof name) || !read_num(&p, d)) { fail(msg, len, "bad scalar line"); return DL_ERR_PARSE; }
      idx = dl_scalar_index(name);
      if (idx < 0) { fail(msg, len, "unknown scalar name"); return DL_ERR_PARSE; }
      P->s[idx] = d[0];
    } else if (strcmp(w, "node") == 0) {
      for (i = 0; i < 6; ++i)
        if (!read_num(&p, &d[i])) { fail(msg, len, "bad node line"); return DL_ERR_PARSE; }
      if (dl_params_add_node(P, d[0], d[1], d[2], (int)d[3], d[4], d[5]) < 0) { fail(msg, len, "too many nodes"); return DL_ERR_PARSE; }
    } else if (strcmp(w, "valve") == 0) {
      double dp[DL_MAX_TABLE], yy[DL_MAX_TABLE];
      int n;
      for (i = 0; i < 11; ++i)
        if (!read_num(&p, &d[i])) { fail(msg, len, "bad valve line"); return DL_ERR_PARSE; }
      n = (int)d[10];
      if (n < 0 || n > DL_MAX_TABLE) { fail(msg, len, "valve table too long"); return DL_ERR_PARSE; }
      for (i = 0; i < n; ++i)
        if (!read_num(&p, &dp[i]) || !read_num(&p, &yy[i])) { fail(msg, len, "bad valve table"); return DL_ERR_PARSE; }
      if (dl_params_add_valve(P, (int)d[0], (int)d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], d[9], n, dp, yy) < 0) {
        fail(msg, len, "too many elements");
        return DL_ERR_PARSE;
      }
    } else if (strcmp(w, "gap") == 0) {
      for (i = 0; i < 6; ++i)
        if (!read_num(&p, &d[i])) { fail(msg, len, "bad gap line"); return DL_ERR_PARSE; }
      if (dl_params_add_gap(P, (int)d[0], (int)d[1], d[2], d[3], d[4], d[5]) < 0) { fail(msg, len, "too many elements"); return DL_ERR_PARSE; }
    } else {
      fail(msg, len, "unknown line in parameter text");
      return DL_ERR_PARSE;
    }
  }
  return dl_params_finalize(P, msg, len);
}
