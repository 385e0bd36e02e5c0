/* SPDX-License-Identifier: Apache-2.0 */
/*
 * oil.h: the aerated-oil law of the nodes: specific volume v(p), its pressure
 * potential, and the pressure of a liquid node and of a gas node from its oil
 * mass.  Inline, because the model evaluates them for every node at every
 * evaluation (model.c); the temperature-dependent properties and the node
 * mass are in oil.c.  Included by internal.h.
 */
#ifndef DAMPERLAB_OIL_H
#define DAMPERLAB_OIL_H
#include "damperlab/damperlab.h"

#include <math.h>

/* Specific volume of aerated oil (m3/kg):
 *   v(p) = va - vb p + vc / (p - p_vap)
 * liquid part (1/rho0)(1 - (p - p_atm)/beta), entrained gas isothermal and
 * referenced to p_vap so that v -> infinity as p -> p_vap: the pressure can
 * never fall below the vapour pressure (gas release / cavitation). */
static inline double dl_spec_volume(const dl_params *P, const dl_oil *o, double p) {
  return o->va - o->vb * p + o->vc / (p - P->s[DL_p_vap]);
}


/* Pressure potential (J/kg), G(p) = integral of v dp from p_atm to p:
 *   G = va (p - pa) - vb/2 (p^2 - pa^2) + vc ln((p - pv)/(pa - pv)).
 * The power dissipated by a mass flow mdot from node i to node j is
 * mdot (G(p_i) - G(p_j)) (docs/theory.md, energy balance). */
static inline double dl_potential(const dl_params *P, const dl_oil *o, double p) {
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
static inline double dl_liquid_pressure(const dl_params *P, const dl_oil *o, double m, double Vg,
                                        double Vw, double *rho_out, double *dp_dm, double *dp_dV) {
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
static inline double dl_gas_volume(double C, double p, double n) {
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
static inline double dl_gas_pressure(const dl_params *P, const dl_oil *o, int node, double m,
                                     double V, double *rho_out, double *dp_dm, double *dp_dV,
                                     double *Vgas) {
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
  if (Vgas) *Vgas = dl_gas_volume(C, p, n);
  return p;
}

/* Node pressure from (m, x), with the oil density there in *rho (kg/m3) and
 * the node's gas volume in *Vgas. */
static inline double dl_node_pressure(const dl_params *P, const dl_oil *o, int i, double m, double x,
                                      double *rho, double *dp_dm, double *dp_dx, double *Vgas) {
  const dl_node *nd = &P->nodes[i];
  double V = nd->V0 + nd->dVdx * x, dpdV = 0.0, p, r;
  if (nd->has_gas) {
    p = dl_gas_pressure(P, o, i, m, V, &r, dp_dm, dp_dx ? &dpdV : NULL, Vgas);
  } else {
    p = dl_liquid_pressure(P, o, m, V, nd->V0 * nd->c_wall, &r, dp_dm, dp_dx ? &dpdV : NULL);
    if (Vgas) *Vgas = 0.0;
  }
  if (rho) *rho = r;
  if (dp_dx) *dp_dx = dpdV * nd->dVdx;
  return p;
}

#endif
