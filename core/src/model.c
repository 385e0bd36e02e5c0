/* SPDX-License-Identifier: Apache-2.0 */
/*
 * model.c: the equations of motion of one hydraulic damper network.
 * Equations only; the derivation is in docs/theory.md.  The network's
 * assembly: node pressures from the oil law (oil.c), element flows from each
 * kind's law (elements.c, elements/<kind>.c, dispatched by the kind tag), the
 * rod force, the seal friction and the self-heating balance.
 *
 * States y = [m_0 .. m_{N-1}, z]: the oil mass of each node (kg) and the
 * presliding deflection of the seal friction (m).  Masses move only through
 * flow elements whose mass flow leaves one node and enters another, so the
 * total oil mass is conserved exactly by the formulation (and by any
 * Runge-Kutta/Rosenbrock step, which preserves linear invariants).
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <string.h>

/* The oil temperature of the model at rest before any step: the measured
 * temperature's input (T_ambient) when the oil follows one (thermal_mode 2),
 * else T_oil (fixed, or the self-heating model's start). */
static double rest_temperature(const dl_params *P) {
  return P->T_mode >= 2 ? P->s[DL_T_ambient] : P->s[DL_T_oil];
}

/* The oil properties at rest_temperature: P->oil itself at T_oil. */
static const dl_oil *rest_oil(const dl_params *P, dl_oil *buf) {
  double T = rest_temperature(P);
  if (T == P->s[DL_T_oil]) return &P->oil;
  dl_oil_at(P, T, buf);
  return buf;
}

double dl_node_mass(const dl_params *P, int i, double p, double x) {
  dl_oil buf;
  if (!P || !P->finalized || i < 0 || i >= P->n_nodes || !(p > P->s[DL_p_vap])) return NAN;
  return dl_node_mass_at(P, rest_oil(P, &buf), i, p, x);
}

int dl_element_flow(const dl_params *P, int k, double p_from, double p_to, double v,
                    double *Q, double *lift) {
  double dmp, dmr, dmv = 0.0, l = 0.0, Fg = 0.0, rb, m;
  const dl_elem *e;
  if (!P || !P->finalized || k < 0 || k >= P->n_elems || !Q) return DL_ERR_ARG;
  if (!(p_from > P->s[DL_p_vap] && p_to > P->s[DL_p_vap])) return DL_ERR_INPUT;
  rb = 0.5 * (1.0 / dl_spec_volume(P, &P->oil, p_from) + 1.0 / dl_spec_volume(P, &P->oil, p_to));
  e = &P->elems[k];
  m = dl_kind_at(e->kind)->flow(P, &P->oil, e, p_from - p_to, rb, v, &dmp, &dmr, &dmv, &l, &Fg);
  *Q = m / rb;
  if (lift) *lift = l;
  return DL_SUCCESS;
}

/* States: node masses, the friction state, and the oil temperature when the
 * self-heating model is on (dl_state_count; inline for model_eval's callers). */
static inline int states_of(const dl_params *P) { return P->n_nodes + 1 + (P->thermal ? 1 : 0); }

/* One model evaluation.  Fills ydot, the outputs, and when requested the
 * Jacobian J = df/dy (row-major n x n) and the input sensitivities
 * fx = df/dx, fv = df/dv.  With power = 0 the outputs leave out the
 * dissipated power (out->P_diss = NaN; its pressure potentials take a log per
 * node), unless the thermal model needs it for dT/dt.  With light = 1 only
 * what the force needs is formed (dl_model_point): the node pressures, the
 * seal friction and the kinds that exert a force (gaps); the other elements'
 * flows are skipped, so ydot is not formed and out->lift, out->flow and
 * out->P_diss are NaN.
 * Returns DL_SUCCESS or DL_ERR_INPUT. */
DL_ALWAYS_INLINE int model_eval(const dl_params *P, double x, double v, double a, const double *y,
                                double *ydot, dl_point *out, double *J, double *fx, double *fv,
                                double *dpdm_out, int power, int light) {
  const int N = P->n_nodes, n = states_of(P);
  double p[DL_MAX_NODES], dpdm[DL_MAX_NODES], dpdx[DL_MAX_NODES], rho[DL_MAX_NODES],
      drho[DL_MAX_NODES], G[DL_MAX_NODES];
  double pa = P->s[DL_p_atm];
  double F = 0.0, Pd = 0.0, Vgas_tot = 0.0, mass = 0.0, pmin = 1e300;
  double T = P->s[DL_T_oil];
  dl_oil oT;
  const dl_oil *o = &P->oil;
  const int deriv = J || fx || fv;     /* stage evaluations skip every derivative */
  const int dnode = deriv || dpdm_out; /* dp/dm of the nodes alone is cheap */
  const int want_G = !light && ((out && power) || P->T_mode == 1);
  const dl_kind *const *kinds = dl_kind_table(); /* flow laws by tag (elements.c) */
  int i, j, k;

  if (!(isfinite(x) && isfinite(v) && isfinite(a))) return DL_ERR_INPUT;
  for (i = 0; i < n; ++i) {
    if (!isfinite(y[i])) return DL_ERR_INPUT;
    ydot[i] = 0.0;
  }
  if (J) memset(J, 0, sizeof(double) * n * n);
  if (fx) memset(fx, 0, sizeof(double) * n);
  if (fv) memset(fv, 0, sizeof(double) * n);
  if (P->T_mode) {
    /* self-heating or measured: the oil properties follow the temperature
     * state, or (measured without lag) the input T_ambient itself */
    T = (P->T_mode == 3) ? P->s[DL_T_ambient] : y[N + 1];
    if (!dl_T_ok(T)) return DL_ERR_INPUT;
    dl_oil_at(P, T, &oT);
    o = &oT;
  }

  for (i = 0; i < N; ++i) {
    double vg = 0.0;
    if (y[i] <= 0.0) return DL_ERR_INPUT;
    p[i] = dl_node_pressure(P, o, i, y[i], x, &rho[i], dnode ? &dpdm[i] : NULL,
                            deriv ? &dpdx[i] : NULL, out ? &vg : NULL);
    if (!isfinite(p[i]) || !(rho[i] > 0.0)) return DL_ERR_INPUT;
    if (dpdm_out) dpdm_out[i] = dpdm[i];
    if (deriv) {
      /* drho/dp = -v'(p) rho^2 */
      double iq = 1.0 / (p[i] - P->s[DL_p_vap]);
      drho[i] = (o->vb + o->vc * iq * iq) * rho[i] * rho[i];
    }
    G[i] = want_G ? dl_potential(P, o, p[i]) : 0.0; /* only the dissipated power needs it */
    Vgas_tot += vg;
    mass += y[i];
    if (p[i] < pmin) pmin = p[i];
    /* rod force from pressure:  F = -sum (p_i - p_atm) dV_i/dx */
    F -= (p[i] - pa) * P->nodes[i].dVdx;
  }

  /* every element, or light only those that exert a force */
  if (light && out)
    for (k = 0; k < P->n_elems; ++k) out->lift[k] = out->flow[k] = NAN;
  for (j = 0; j < (light ? P->n_force : P->n_elems); ++j) {
    const dl_elem *e;
    int fi, ti;
    double mdot, dm_ddp = 0.0, dm_drho = 0.0, dm_dv = 0.0, lift = 0.0, Fg = 0.0;
    double rb;
    k = light ? P->force_elems[j] : j;
    e = &P->elems[k];
    fi = e->from;
    ti = e->to;
    rb = 0.5 * (rho[fi] + rho[ti]);
    /* the kind's flow law (elements/<kind>.c), through the kind table */
    mdot = kinds[e->kind - 1]->flow(P, o, e, p[fi] - p[ti], rb, v, deriv ? &dm_ddp : NULL,
                                    deriv ? &dm_drho : NULL, deriv ? &dm_dv : NULL, &lift, &Fg);
    F += Fg;
    Pd += mdot * (G[fi] - G[ti]) + Fg * v;
    ydot[fi] -= mdot;
    ydot[ti] += mdot;
    if (out) {
      out->lift[k] = lift;
      out->flow[k] = mdot / rb;
    }
    if (J || fx) {
      /* d mdot / d p_from and d p_to, then chain through p(m, x) */
      double dmf = dm_ddp + dm_drho * 0.5 * drho[fi];
      double dmt = -dm_ddp + dm_drho * 0.5 * drho[ti];
      if (J) {
        J[fi * n + fi] -= dmf * dpdm[fi];
        J[fi * n + ti] -= dmt * dpdm[ti];
        J[ti * n + fi] += dmf * dpdm[fi];
        J[ti * n + ti] += dmt * dpdm[ti];
      }
      if (fx) {
        double dmx = dmf * dpdx[fi] + dmt * dpdx[ti];
        fx[fi] -= dmx;
        fx[ti] += dmx;
      }
    }
    if (fv) {
      fv[fi] -= dm_dv;
      fv[ti] += dm_dv;
    }
  }

  /* Seal friction, elastic presliding (Dahl/LuGre form without Stribeck):
   *   dz/dt = v - |v|_e z / z_c,   z_c = F_c / k,   |v|_e = sqrt(v^2 + eps^2)
   *   F_f   = k z + c dz/dt + c_v v
   * Dissipated power F_f v - k z dz/dt (the elastic energy k z^2/2 is stored).
   * With a friction node j the Coulomb level grows with its gauge pressure,
   *   F_c = F_coulomb + F_coulomb_per_Pa smax(p_j - p_atm),
   * smax the C1 quadratic max(., 0) over +-DL_FRICTION_P_CORNER (dl_ramp_c1),
   * and d(dz/dt)/dm_j = |v|_e z / (z_c^2 k) dF_c/dp_j dp_j/dm_j (x likewise). */
  {
    double Fc = P->s[DL_F_coulomb], kz = P->s[DL_k_presliding];
    double cz = P->s[DL_c_presliding], cvis = P->s[DL_c_viscous];
    double z = y[N], zd = 0.0, Ff, dFc = 0.0;
    const int fn = P->fric_node;
    if (fn >= 0) {
      double ds, sm = dl_ramp_c1(p[fn] - pa, DL_FRICTION_P_CORNER, INFINITY, &ds);
      Fc += P->s[DL_F_coulomb_per_Pa] * sm;
      dFc = P->s[DL_F_coulomb_per_Pa] * ds;
    }
    if (Fc > 0.0 && kz > 0.0) {
      double zc = Fc / kz, ve = P->s[DL_v_eps];
      double av = sqrt(v * v + ve * ve);
      zd = v - av * z / zc;
      if (J) J[N * n + N] = -av / zc;
      if (fv) fv[N] = 1.0 - (v / av) * z / zc;
      if (fn >= 0 && (J || fx)) {
        double dzd = av * z / (zc * zc * kz) * dFc; /* d(dz/dt)/dp_j */
        if (J) J[N * n + fn] += dzd * dpdm[fn];
        if (fx) fx[N] += dzd * dpdx[fn];
      }
      Ff = kz * z + cz * zd + cvis * v;
      Pd += Ff * v - kz * z * zd;
    } else {
      Ff = cvis * v;
      Pd += Ff * v;
    }
    ydot[N] = zd;
    F += Ff;
    if (out) {
      out->z = z;
      out->F_friction = Ff;
    }
  }

  /* inertia of the moving parts seen by the load cell */
  F += P->s[DL_m_moving] * a;

  /* lumped self-heating: C dT/dt = P_diss - hA (T - T_ambient).  Its Jacobian
   * row keeps only the cooling term: the heating couples to the fast states
   * weakly and slowly (time constant C/hA of minutes), which the integrators'
   * error control absorbs. */
  if (P->thermal) {
    if (P->T_mode == 1) {
      double C = P->s[DL_C_thermal], hA = P->s[DL_hA_thermal];
      ydot[N + 1] = (Pd - hA * (T - P->s[DL_T_ambient])) / C;
      if (J) J[(N + 1) * n + N + 1] = -hA / C;
    } else {
      /* measured oil temperature through a first-order lag:
       *   dT/dt = (T_in - T) / T_lag,  T_in = T_ambient (the bulk call sets it) */
      double tau = P->s[DL_T_lag_s];
      ydot[N + 1] = (P->s[DL_T_ambient] - T) / tau;
      if (J) J[(N + 1) * n + N + 1] = -1.0 / tau;
    }
  }

  if (out) {
    out->F = F;
    for (i = 0; i < DL_MAX_NODES; ++i) out->p[i] = (i < N) ? p[i] : 0.0;
    for (k = P->n_elems; k < DL_MAX_ELEMS; ++k) {
      out->lift[k] = 0.0;
      out->flow[k] = 0.0;
    }
    out->V_gas = Vgas_tot;
    out->P_diss = want_G ? Pd : NAN;
    out->oil_mass = mass;
    out->p_min = pmin;
    out->cavitation = pmin < P->s[DL_p_cavitation];
    out->T = T;
  }
  if (!isfinite(F)) return DL_ERR_INPUT;
  return DL_SUCCESS;
}

int dl_model_eval(const dl_params *P, double x, double v, double a, const double *y,
                  double *ydot, dl_point *out, double *J, double *fx, double *fv,
                  double *dpdm_out) {
  return model_eval(P, x, v, a, y, ydot, out, J, fx, fv, dpdm_out, 1, 0);
}

int dl_model_eval_power(const dl_params *P, double x, double v, double a, const double *y,
                        double *ydot, dl_point *out, double *J, double *fx, double *fv,
                        double *dpdm_out, int power) {
  /* the same call with the derivatives spelled NULL: the Newton's Jacobian-free
   * evaluation gets its own inlined copy, without the derivative branches */
  if (!J && !fx && !fv) return model_eval(P, x, v, a, y, ydot, out, NULL, NULL, NULL, dpdm_out, power, 0);
  return model_eval(P, x, v, a, y, ydot, out, J, fx, fv, dpdm_out, power, 0);
}

/* The outputs the force needs at (x, v, a, y), without the flows of the
 * elements that exert no force (see model_eval, light): out->F, p, V_gas, z,
 * F_friction, oil_mass, T, p_min and cavitation are those of dl_model_eval,
 * bit for bit; out->lift, out->flow and out->P_diss are NaN. */
int dl_model_point(const dl_params *P, double x, double v, double a, const double *y,
                   dl_point *out) {
  double ydot[DL_MAX_STATES];
  return model_eval(P, x, v, a, y, ydot, out, NULL, NULL, NULL, NULL, 0, 1);
}

int dl_state_count(const dl_params *P) { return P ? states_of(P) : 0; }

int dl_model_rhs(const dl_params *P, double x, double v, double a, const double *y,
                 double *ydot, dl_point *out) {
  if (!P || !P->finalized || !y || !ydot) return DL_ERR_ARG;
  return dl_model_eval(P, x, v, a, y, ydot, out, NULL, NULL, NULL, NULL);
}

int dl_model_jacobian(const dl_params *P, double x, double v, double a, const double *y,
                      double *J) {
  double f[DL_MAX_STATES];
  if (!P || !P->finalized || !y || !J) return DL_ERR_ARG;
  return dl_model_eval(P, x, v, a, y, f, NULL, J, NULL, NULL, NULL);
}

/* Model Exchange states: the core's and the rod position x_r. */
int dl_me_state_count(const dl_params *P) { return P ? dl_state_count(P) + 1 : 0; }

/* The Model Exchange right-hand side, y = [core states, x_r] (damperlab.h):
 *   v_e = v + s_v tc,  x_e = x + v t + s_v tc (t - tc / 2),  tc = min(t, 64 span),
 *   f_core = f(x_r, v_e, a, y_core),  dx_r/dt = v_e + (x_e - x_r) / tau_x.
 * Jacobian (m = n + 1 states, row-major m x m) from the core's df/dy and df/dx:
 *   J[i][j] = df_i/dy_j,  J[i][n] = df_i/dx,  J[n][j] = 0,  J[n][n] = -1/tau_x;
 * sensitivities to the sample, with g = dv_e/dv = 1 + tc / span and
 * q = dx_e/dv = t + tc (t - tc / 2) / span (g = 1, q = t without a span):
 *   fx = (0, .., 0, 1/tau_x),  fv = (g df/dv, g + q / tau_x). */
int dl_me_rhs(const dl_params *P, const dl_me_input *u, double tau_x, const double *y,
              double *ydot, dl_point *out, double *J, double *fx, double *fv) {
  double Jc[DL_MAX_STATES * DL_MAX_STATES], fxc[DL_MAX_STATES], fvc[DL_MAX_STATES];
  double t, tc = 0.0, sv = 0.0, g = 1.0, q, ve, xe;
  const int deriv = J || fx || fv;
  int n, m, i, j, rc;
  if (!P || !P->finalized || !u || !y || !ydot) return DL_ERR_ARG;
  if (!(tau_x > 0.0) || !isfinite(tau_x)) return DL_ERR_ARG;
  if (!(isfinite(u->age) && isfinite(u->v_prev) && isfinite(u->span))) return DL_ERR_INPUT;
  t = u->age > 0.0 ? u->age : 0.0;
  q = t;
  if (u->span > 0.0) {
    tc = t < DL_ME_SLOPE_SPANS * u->span ? t : DL_ME_SLOPE_SPANS * u->span;
    sv = (u->v - u->v_prev) / u->span;
    g = 1.0 + tc / u->span;
    q = t + tc * (t - 0.5 * tc) / u->span;
  }
  ve = u->v + sv * tc;
  xe = u->x + u->v * t + sv * tc * (t - 0.5 * tc);
  n = dl_state_count(P);
  m = n + 1;
  rc = dl_model_eval(P, y[n], ve, u->a, y, ydot, out, deriv ? Jc : NULL, deriv ? fxc : NULL,
                     deriv ? fvc : NULL, NULL);
  if (rc) return rc;
  ydot[n] = ve + (xe - y[n]) / tau_x;
  if (J) {
    for (i = 0; i < n; ++i) {
      for (j = 0; j < n; ++j) J[i * m + j] = Jc[i * n + j];
      J[i * m + n] = fxc[i];
    }
    for (j = 0; j < n; ++j) J[n * m + j] = 0.0;
    J[n * m + n] = -1.0 / tau_x;
  }
  if (fx) {
    for (i = 0; i < n; ++i) fx[i] = 0.0;
    fx[n] = 1.0 / tau_x;
  }
  if (fv) {
    for (i = 0; i < n; ++i) fv[i] = g * fvc[i];
    fv[n] = g + q / tau_x;
  }
  return DL_SUCCESS;
}

/* Static equilibrium at extension x0: all nodes at one pressure p with the
 * total oil mass of the reference state (the fill),  sum_i m_i(p, x0, T) = m_total,
 * at the rest temperature T (rest_temperature: with a measured oil temperature
 * its input, so a run that starts warm starts at rest at its first sample; the
 * oil's expansion raises p through the gas charge, whose constant scales with T).
 * Each m_i(p) is increasing in p, so bisection on p is safe. */
int dl_model_equilibrium(const dl_params *P, double x0, double *y) {
  int i, it;
  double lo, hi, T;
  dl_oil buf;
  const dl_oil *o;
  if (!P || !P->finalized || !y) return DL_ERR_ARG;
  if (!isfinite(x0) || x0 < P->s[DL_x_min] || x0 > P->s[DL_x_max]) return DL_ERR_INPUT;
  T = rest_temperature(P);
  if (!dl_T_ok(T)) return DL_ERR_INPUT;
  o = rest_oil(P, &buf);
  lo = P->s[DL_p_vap] * (1.0 + 1e-9) + 1e-6;
  hi = 1e9;
  for (it = 0; it < 200; ++it) {
    double pm = sqrt(lo * hi), tot = 0.0;
    for (i = 0; i < P->n_nodes; ++i) tot += dl_node_mass_at(P, o, i, pm, x0);
    if (tot > P->m_total) hi = pm;
    else lo = pm;
    if (hi - lo < 1e-13 * hi) break;
  }
  {
    double pm = 0.5 * (lo + hi);
    for (i = 0; i < P->n_nodes; ++i) y[i] = dl_node_mass_at(P, o, i, pm, x0);
  }
  /* restore the total exactly (bisection leaves a tiny residual) */
  {
    double tot = 0.0;
    for (i = 0; i < P->n_nodes; ++i) tot += y[i];
    for (i = 0; i < P->n_nodes; ++i) y[i] *= P->m_total / tot;
  }
  y[P->n_nodes] = 0.0;
  if (P->thermal) y[P->n_nodes + 1] = T;
  return DL_SUCCESS;
}
