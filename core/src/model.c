/*
 * model.c: the equations of motion of one hydraulic damper network.
 * Equations only; the derivation is in docs/theory.md.  Every force or flow
 * law is a small function with its formula in the comment above it.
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

/* Specific volume of aerated oil (m3/kg):
 *   v(p) = va - vb p + vc / (p - p_vap)
 * liquid part (1/rho0)(1 - (p - p_atm)/beta), entrained gas isothermal and
 * referenced to p_vap so that v -> infinity as p -> p_vap: the pressure can
 * never fall below the vapour pressure (gas release / cavitation). */
double dl_spec_volume(const dl_params *P, const dl_oil *o, double p) {
  return o->va - o->vb * p + o->vc / (p - P->s[DL_p_vap]);
}


/* Pressure potential (J/kg), G(p) = integral of v dp from p_atm to p:
 *   G = va (p - pa) - vb/2 (p^2 - pa^2) + vc ln((p - pv)/(pa - pv)).
 * The power dissipated by a mass flow mdot from node i to node j is
 * mdot (G(p_i) - G(p_j)) (docs/theory.md, energy balance). */
double dl_potential(const dl_params *P, const dl_oil *o, double p) {
  double pa = P->s[DL_p_atm], pv = P->s[DL_p_vap];
  return o->va * (p - pa) - 0.5 * o->vb * (p * p - pa * pa) +
         o->vc * log((p - pv) / (pa - pv));
}

/* Pressure of a liquid node from its oil mass m and geometric volume Vg,
 * with wall compliance Vw (m3/Pa):  m v(p) = Vg + Vw (p - p_atm).
 * With q = p - p_vap this is the quadratic (multiplied through by m, so that
 * no 1/m is needed)  B q^2 - S q - c = 0,
 *   B = m vb + Vw,  S = m (va - vb pv) - Vg + Vw (pa - pv),  c = m vc,
 * whose positive root is taken in the cancellation-free form.  The density
 * rho = m / (Vg + Vw (p - pa)) is formed from the same root in parallel with q
 * (for S >= 0, with N = S + sqrt(S^2 + 4 B c) and q = N / (2B)):
 *   rho = 2 B m / (2 B (Vg + Vw (pv - pa)) + Vw N).
 * Returns p; *rho_out, *dp_dm and *dp_dV:  g = q^2 / (B q^2 + c),
 *   dp/dV = -g,  dp/dm = g (Vg + Vw (p - pa)) / m = g / rho. */
static double liquid_pressure(const dl_params *P, const dl_oil *o, double m, double Vg, double Vw,
                              double *rho_out, double *dp_dm, double *dp_dV) {
  double pa = P->s[DL_p_atm], pv = P->s[DL_p_vap];
  double B = m * o->vb + Vw;
  double S = m * (o->va - o->vb * pv) - Vg + Vw * (pa - pv);
  double c = m * o->vc;
  double disc = sqrt(S * S + 4.0 * B * c);
  double q, rho, p;
  if (S >= 0.0) {
    double Nr = S + disc;
    q = Nr / (2.0 * B);
    rho = 2.0 * B * m / (2.0 * B * (Vg + Vw * (pv - pa)) + Vw * Nr);
  } else {
    q = (2.0 * c) / (disc - S);
    rho = m / (Vg + Vw * (pv - pa + q));
  }
  p = pv + q;
  *rho_out = rho;
  if (dp_dm || dp_dV) {
    double g = q * q / (B * q * q + c);
    if (dp_dm) *dp_dm = g / rho;
    if (dp_dV) *dp_dV = -g;
  }
  return p;
}

/* Gas volume of a polytropic charge, V = (C/p)^(1/n); n = 1 without pow(). */
static double gas_volume(double C, double p, double n) {
  return (n == 1.0) ? C / p : pow(C / p, 1.0 / n);
}

/* Pressure of a node holding free gas (polytropic, p Vgas^n = C) and oil:
 *   h(p) = m v(p) + (C/p)^(1/n) - V = 0,
 * solved by a safeguarded Newton iteration (h is strictly decreasing and
 * convex).  Newton's error after an update d is e = h''/(2 h') d^2, and term
 * by term (oil: 1/(p - p_vap); gas: (1 + 1/n)/(2p); n >= 1)
 *   |h''/(2 h')| <= 1/(p - p_vap),
 * so it stops once |d| <= 1e-4 p: the pressure is then within
 * 1e-8 p^2/(p - p_vap) (7e-3 Pa at 7 bar, far inside any tolerance).  The
 * start (oil at its fill-pressure specific volume: gas volume
 * Vg0 = V - m v(p_fill), p0 = C / Vg0^n) is close enough that this usually
 * takes one update; for n = 1 that first update's reciprocals come straight
 * from Vg0 (1/p0 = Vg0/C, 1/(p0 - pv) = Vg0/(C - pv Vg0)), not one after the
 * other.  The oil's specific volume at the result is the last iterate's plus
 * v'(p) d (its error, v'' d^2/2, is below 1e-8 of v), and *rho_out = 1/v.
 * The derivatives use the last iterate's slope (relative error 1e-4 at most,
 * ample for the Jacobian). */
static double gas_pressure(const dl_params *P, const dl_oil *o, int node, double m, double V,
                           double *rho_out, double *dp_dm, double *dp_dV, double *Vgas) {
  double C = P->gas_C[node] * o->gas_scale, n = P->s[DL_gas_n], pv = P->s[DL_p_vap];
  double inv_n = 1.0 / n;
  /* start: oil at the specific volume of the fill pressure */
  double vg0 = V - m * dl_spec_volume(P, o, P->nodes[node].gas_p0);
  double vstart = (vg0 > 1e-3 * V) ? vg0 : 1e-3 * V;
  double p, ip, iq, hp = -1.0, vs = o->va;
  int it;
  if (n == 1.0) {
    p = C / vstart;
    ip = vstart / C;
    iq = vstart / (C - pv * vstart);
  } else {
    p = C / pow(vstart, n);
    ip = 1.0 / p;
    iq = 1.0 / (p - pv);
  }
  for (it = 0; it < 60; ++it) {
    double vgas = (n == 1.0) ? C * ip : pow(C * ip, inv_n);
    double h, dp, pn, vp;
    vs = o->va - o->vb * p + o->vc * iq;
    vp = -(o->vb + o->vc * iq * iq); /* v'(p) */
    h = m * vs + vgas - V;
    hp = m * vp - inv_n * vgas * ip;
    dp = -h / hp;
    pn = p + dp;
    if (pn <= pv) pn = 0.5 * (p + pv);
    if (fabs(pn - p) <= 1e-4 * p) {
      vs += vp * (pn - p);
      p = pn;
      break;
    }
    p = pn;
    ip = 1.0 / p;
    iq = 1.0 / (p - pv);
    vs = o->va - o->vb * p + o->vc * iq; /* the value at p, should the loop end here */
  }
  *rho_out = 1.0 / vs;
  if (dp_dm) *dp_dm = -vs / hp;
  if (dp_dV) *dp_dV = 1.0 / hp;
  if (Vgas) *Vgas = gas_volume(C, p, n);
  return p;
}

/* Node pressure from (m, x), with the oil density there in *rho (kg/m3) and
 * the node's gas volume in *Vgas. */
static inline double node_pressure(const dl_params *P, const dl_oil *o, int i, double m, double x,
                                   double *rho, double *dp_dm, double *dp_dx, double *Vgas) {
  const dl_node *nd = &P->nodes[i];
  double V = nd->V0 + nd->dVdx * x, dpdV = 0.0, p, r;
  if (nd->has_gas) {
    p = gas_pressure(P, o, i, m, V, &r, dp_dm, dp_dx ? &dpdV : NULL, Vgas);
  } else {
    p = liquid_pressure(P, o, m, V, nd->V0 * nd->c_wall, &r, dp_dm, dp_dx ? &dpdV : NULL);
    if (Vgas) *Vgas = 0.0;
  }
  if (rho) *rho = r;
  if (dp_dx) *dp_dx = dpdV * nd->dVdx;
  return p;
}

/* The exported forms of the two laws (internal.h); the evaluation below calls
 * the inline ones, so that the compiler can interleave nodes and elements. */
double dl_node_pressure(const dl_params *P, const dl_oil *o, int i, double m, double x,
                        double *rho, double *dp_dm, double *dp_dx, double *Vgas) {
  return node_pressure(P, o, i, m, x, rho, dp_dm, dp_dx, Vgas);
}

/* Regularised signed square root used by the orifice law:
 *   s(dp) = sign(dp) sqrt(|dp|)                  for |dp| >= dp_tr
 *   s(dp) = sqrt(dp_tr) (5u/4 - u^3/4), u = dp/dp_tr  otherwise,
 * C1-continuous at |dp| = dp_tr and linear (laminar) at dp = 0. */
static double signed_sqrt(double dp, double dp_tr, double *ds) {
  double a = fabs(dp);
  if (a >= dp_tr) {
    double r = sqrt(a);
    if (ds) *ds = 0.5 / r;
    return dp >= 0.0 ? r : -r;
  } else {
    double st = sqrt(dp_tr), u = dp / dp_tr;
    if (ds) *ds = (1.25 - 0.75 * u * u) / st;
    return st * (1.25 * u - 0.25 * u * u * u);
  }
}

/* Density-weighted root of the orifice law, r(dp) = sqrt(2 rb) s(dp):
 *   r = sign(dp) sqrt(2 rb |dp|)   for |dp| >= dp_tr (one root instead of two),
 *   r = sqrt(2 rb) s(dp)           below (the laminar cubic of signed_sqrt);
 * dr/d(dp) in *dr: r / (2 dp) above, sqrt(2 rb) s'(dp) below. */
static double orifice_root(double dp, double dp_tr, double rb, double *dr) {
  double a = fabs(dp);
  if (a >= dp_tr) {
    double r = sqrt(2.0 * rb * a);
    if (dr) *dr = 0.5 * r / a;
    return dp >= 0.0 ? r : -r;
  } else {
    double ds, s = signed_sqrt(dp, dp_tr, dr ? &ds : NULL), sr = sqrt(2.0 * rb);
    if (dr) *dr = sr * ds;
    return sr * s;
  }
}

/* Valve lift y(dp) from the piecewise-linear table (0 for dp <= 0),
 * clipped at the stop y_max; its slope in *dy. */
static double valve_lift(const dl_elem *e, double dp, double *dy) {
  *dy = 0.0;
  if (dp <= 0.0 || e->n_table < 2) return 0.0;
  int n = e->n_table;
  double y;
  if (dp >= e->dp_table[n - 1]) {
    y = e->y_table[n - 1];
  } else {
    int lo = 0, hi = n - 1;
    while (hi - lo > 1) {
      int mid = (lo + hi) >> 1;
      if (e->dp_table[mid] <= dp) lo = mid; else hi = mid;
    }
    double s = e->s_table[lo]; /* (y[hi] - y[lo]) / (dp[hi] - dp[lo]), from finalize */
    y = e->y_table[lo] + s * (dp - e->dp_table[lo]);
    *dy = s;
  }
  if (e->y_max > 0.0 && y >= e->y_max) { y = e->y_max; *dy = 0.0; }
  return y;
}

/* Effective valve area (m2) and its derivative with respect to dp:
 *   A_open = A_bleed + pi D_seat y(dp)
 *   1/A^2  = 1/A_open^2 + 1/(ScaleAch A_ch)^2      (channel in series)
 *   A_eff  = K A */
static double valve_area(const dl_elem *e, double dp, double *dA, double *lift) {
  double dy, y = valve_lift(e, dp, &dy);
  double Ao = e->A_bleed + M_PI * e->D_seat * y, dAo = M_PI * e->D_seat * dy;
  double A = Ao, dAdAo = 1.0;
  *lift = y;
  if (Ao <= 0.0) { if (dA) *dA = 0.0; return 0.0; }
  if (e->A_channel > 0.0) {
    double Ach = e->scale_channel * e->A_channel;
    double r = sqrt(Ao * Ao + Ach * Ach);
    A = Ao * Ach / r;
    if (dA) dAdAo = Ach * Ach * Ach / (r * r * r);
  }
  if (dA) *dA = e->K * dAdAo * dAo;
  return e->K * A;
}

/* Mass flow (kg/s) of one element from its pressure drop dp = p_from - p_to,
 * mean density rb and rod velocity v, with its partial derivatives (skipped
 * when dm_ddp is NULL; then dm_drho and dm_dv may be NULL too), the valve
 * lift and the shear force the element puts on the rod (gaps only).
 *  valve: mdot = Cd A_eff(dp) sqrt(2 rb) s(dp) = Cd A_eff(dp) r(dp)
 *  gap (thesis eq. 5): Q = pi D (b^3 dp / (12 mu l) + wall_sign v b / 2),
 *       mdot = rb Q, and the shear force on the piston
 *       F_gap = pi D (-wall_sign dp b / 2 + mu l v / b). */
static inline double elem_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp,
                               double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                               double *lift, double *F_gap) {
  double mdot;
  const int deriv = dm_ddp != NULL;
  (void)P;
  if (deriv) *dm_dv = 0.0;
  *lift = 0.0; *F_gap = 0.0;
  if (e->kind == DL_ELEM_VALVE) {
    double dA, r, dr;
    double A = valve_area(e, dp, deriv ? &dA : NULL, lift);
    if (A == 0.0) { /* shut and without bleed: no flow, and A = dA = 0 zero every derivative */
      if (deriv) { *dm_ddp = 0.0; *dm_drho = 0.0; }
      return 0.0;
    }
    r = orifice_root(dp, e->dp_tr * o->dp_scale, rb, deriv ? &dr : NULL);
    mdot = e->Cd * A * r;
    if (deriv) {
      *dm_ddp = e->Cd * (dA * r + A * dr);
      *dm_drho = 0.5 * mdot / rb; /* r grows as sqrt(rb) */
    }
  } else {
    double cp = M_PI * e->D * e->b * e->b * e->b / (12.0 * o->mu * e->l);
    double cv = M_PI * e->D * e->wall_sign * e->b * 0.5;
    double Q = cp * dp + cv * v;
    *F_gap = M_PI * e->D * (-e->wall_sign * dp * e->b * 0.5 + o->mu * e->l * v / e->b);
    mdot = rb * Q;
    if (deriv) {
      *dm_ddp = rb * cp;
      *dm_drho = Q;
      *dm_dv = rb * cv;
    }
  }
  return mdot;
}
double dl_elem_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp, double rb, double v,
                    double *dm_ddp, double *dm_drho, double *dm_dv, double *lift, double *F_gap) {
  return elem_flow(P, o, e, dp, rb, v, dm_ddp, dm_drho, dm_dv, lift, F_gap);
}

double dl_node_mass(const dl_params *P, int i, double p, double x) {
  if (!P || !P->finalized || i < 0 || i >= P->n_nodes || !(p > P->s[DL_p_vap])) return NAN;
  return dl_node_mass_at(P, i, p, x);
}

int dl_element_flow(const dl_params *P, int k, double p_from, double p_to, double v,
                    double *Q, double *lift) {
  double dmp, dmr, dmv, l, Fg, rb, m;
  if (!P || !P->finalized || k < 0 || k >= P->n_elems || !Q) return DL_ERR_ARG;
  if (!(p_from > P->s[DL_p_vap] && p_to > P->s[DL_p_vap])) return DL_ERR_INPUT;
  rb = 0.5 * (1.0 / dl_spec_volume(P, &P->oil, p_from) + 1.0 / dl_spec_volume(P, &P->oil, p_to));
  m = dl_elem_flow(P, &P->oil, &P->elems[k], p_from - p_to, rb, v, &dmp, &dmr, &dmv, &l, &Fg);
  *Q = m / rb;
  if (lift) *lift = l;
  return DL_SUCCESS;
}

/* One model evaluation.  Fills ydot, the outputs, and when requested the
 * Jacobian J = df/dy (row-major n x n) and the input sensitivities
 * fx = df/dx, fv = df/dv.  With power = 0 the outputs leave out the
 * dissipated power (out->P_diss = NaN; its pressure potentials take a log per
 * node), unless the thermal model needs it for dT/dt.
 * Returns DL_SUCCESS or DL_ERR_INPUT. */
static inline int model_eval(const dl_params *P, double x, double v, double a, const double *y,
                             double *ydot, dl_point *out, double *J, double *fx, double *fv,
                             double *dpdm_out, int power) {
  const int N = P->n_nodes, n = dl_state_count(P);
  double p[DL_MAX_NODES], dpdm[DL_MAX_NODES], dpdx[DL_MAX_NODES], rho[DL_MAX_NODES],
      drho[DL_MAX_NODES], G[DL_MAX_NODES];
  double pa = P->s[DL_p_atm];
  double F = 0.0, Pd = 0.0, Vgas_tot = 0.0, mass = 0.0, pmin = 1e300;
  double T = P->s[DL_T_oil];
  dl_oil oT;
  const dl_oil *o = &P->oil;
  const int deriv = J || fx || fv; /* stage evaluations skip every derivative */
  const int dnode = deriv || dpdm_out; /* dp/dm of the nodes alone is cheap */
  const int want_G = (out && power) || P->thermal;
  int i, k;

  if (!(isfinite(x) && isfinite(v) && isfinite(a))) return DL_ERR_INPUT;
  for (i = 0; i < n; ++i) {
    if (!isfinite(y[i])) return DL_ERR_INPUT;
    ydot[i] = 0.0;
  }
  if (J) memset(J, 0, sizeof(double) * n * n);
  if (fx) memset(fx, 0, sizeof(double) * n);
  if (fv) memset(fv, 0, sizeof(double) * n);
  if (P->thermal) {
    /* self-heating: the oil properties follow the temperature state */
    T = y[N + 1];
    if (!(T > 150.0 && T < 600.0)) return DL_ERR_INPUT;
    dl_oil_at(P, T, &oT);
    o = &oT;
  }

  for (i = 0; i < N; ++i) {
    double vg = 0.0;
    if (y[i] <= 0.0) return DL_ERR_INPUT;
    p[i] = node_pressure(P, o, i, y[i], x, &rho[i], dnode ? &dpdm[i] : NULL,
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

  for (k = 0; k < P->n_elems; ++k) {
    const dl_elem *e = &P->elems[k];
    int fi = e->from, ti = e->to;
    double mdot, dm_ddp = 0.0, dm_drho = 0.0, dm_dv = 0.0, lift, Fg;
    double rb = 0.5 * (rho[fi] + rho[ti]);
    mdot = elem_flow(P, o, e, p[fi] - p[ti], rb, v, deriv ? &dm_ddp : NULL, deriv ? &dm_drho : NULL,
                     deriv ? &dm_dv : NULL, &lift, &Fg);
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
   * Dissipated power F_f v - k z dz/dt (the elastic energy k z^2/2 is stored). */
  {
    double Fc = P->s[DL_F_coulomb], kz = P->s[DL_k_presliding];
    double cz = P->s[DL_c_presliding], cvis = P->s[DL_c_viscous];
    double z = y[N], zd = 0.0, Ff;
    if (Fc > 0.0 && kz > 0.0) {
      double zc = Fc / kz, ve = P->s[DL_v_eps];
      double av = sqrt(v * v + ve * ve);
      zd = v - av * z / zc;
      if (J) J[N * n + N] = -av / zc;
      if (fv) fv[N] = 1.0 - (v / av) * z / zc;
      Ff = kz * z + cz * zd + cvis * v;
      Pd += Ff * v - kz * z * zd;
    } else {
      Ff = cvis * v;
      Pd += Ff * v;
    }
    ydot[N] = zd;
    F += Ff;
    if (out) { out->z = z; out->F_friction = Ff; }
  }

  /* inertia of the moving parts seen by the load cell */
  F += P->s[DL_m_moving] * a;

  /* lumped self-heating: C dT/dt = P_diss - hA (T - T_ambient).  Its Jacobian
   * row keeps only the cooling term: the heating couples to the fast states
   * weakly and slowly (time constant C/hA of minutes), which the integrators'
   * error control absorbs. */
  if (P->thermal) {
    double C = P->s[DL_C_thermal], hA = P->s[DL_hA_thermal];
    ydot[N + 1] = (Pd - hA * (T - P->s[DL_T_ambient])) / C;
    if (J) J[(N + 1) * n + N + 1] = -hA / C;
  }

  if (out) {
    out->F = F;
    for (i = 0; i < DL_MAX_NODES; ++i) out->p[i] = (i < N) ? p[i] : 0.0;
    for (k = P->n_elems; k < DL_MAX_ELEMS; ++k) { out->lift[k] = 0.0; out->flow[k] = 0.0; }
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
  return model_eval(P, x, v, a, y, ydot, out, J, fx, fv, dpdm_out, 1);
}

/* dl_model_eval without the dissipated power in *out (see model_eval) */
int dl_model_eval_np(const dl_params *P, double x, double v, double a, const double *y,
                     double *ydot, dl_point *out, double *J, double *fx, double *fv,
                     double *dpdm_out) {
  return model_eval(P, x, v, a, y, ydot, out, J, fx, fv, dpdm_out, 0);
}

/* States: node masses, the friction state, and the oil temperature when the
 * self-heating model is on. */
int dl_state_count(const dl_params *P) { return P ? P->n_nodes + 1 + (P->thermal ? 1 : 0) : 0; }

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

/* Static equilibrium at extension x0: all nodes at one pressure p with the
 * total oil mass of the reference state,  sum_i m_i(p, x0) = m_total.
 * Each m_i(p) is increasing in p, so bisection on p is safe. */
int dl_model_equilibrium(const dl_params *P, double x0, double *y) {
  int i, it;
  double lo, hi;
  if (!P || !P->finalized || !y) return DL_ERR_ARG;
  if (!isfinite(x0) || x0 < P->s[DL_x_min] || x0 > P->s[DL_x_max]) return DL_ERR_INPUT;
  lo = P->s[DL_p_vap] * (1.0 + 1e-9) + 1e-6;
  hi = 1e9;
  for (it = 0; it < 200; ++it) {
    double pm = sqrt(lo * hi), tot = 0.0;
    for (i = 0; i < P->n_nodes; ++i) tot += dl_node_mass_at(P, i, pm, x0);
    if (tot > P->m_total) hi = pm; else lo = pm;
    if (hi - lo < 1e-13 * hi) break;
  }
  {
    double pm = 0.5 * (lo + hi);
    for (i = 0; i < P->n_nodes; ++i) y[i] = dl_node_mass_at(P, i, pm, x0);
  }
  /* restore the total exactly (bisection leaves a tiny residual) */
  {
    double tot = 0.0;
    for (i = 0; i < P->n_nodes; ++i) tot += y[i];
    for (i = 0; i < P->n_nodes; ++i) y[i] *= P->m_total / tot;
  }
  y[P->n_nodes] = 0.0;
  if (P->thermal) y[P->n_nodes + 1] = P->s[DL_T_oil];
  return DL_SUCCESS;
}

/* Oil mass a node holds at pressure p and extension x (at the run temperature T_oil):
 *   liquid node: (Vg + Vw (p - pa)) / v(p);  gas node: (V - (C/p)^(1/n)) / v(p). */
double dl_node_mass_at(const dl_params *P, int i, double p, double x) {
  const dl_node *nd = &P->nodes[i];
  double V = nd->V0 + nd->dVdx * x;
  double vs = dl_spec_volume(P, &P->oil, p);
  if (nd->has_gas) {
    double vg = gas_volume(P->gas_C[i], p, P->s[DL_gas_n]);
    double vo = V - vg;
    return vo > 0.0 ? vo / vs : 0.0;
  }
  return (V + nd->V0 * nd->c_wall * (p - P->s[DL_p_atm])) / vs;
}
