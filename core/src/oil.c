/* SPDX-License-Identifier: Apache-2.0 */
/*
 * oil.c: the aerated oil, each law once: density, bulk modulus and viscosity
 * at a temperature (dl_oil_props, dl_oil_at) and the oil mass a node holds at
 * a pressure.  The specific-volume law and the node pressures it gives are
 * in oil.h (inline: the step evaluates them per node).
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>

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
void dl_oil_props(const dl_params *P, double T, double *rho0, double *beta, double *nu) {
  const double *s = P->s;
  double dT = T - s[DL_T_ref];
  *rho0 = s[DL_rho_ref] / (1.0 + s[DL_thermal_expansion] * dT);
  *beta = s[DL_beta_ref] + s[DL_beta_dT] * dT;
  if (*beta < 1e8) *beta = 1e8;
  *nu = walther_nu(s[DL_nu1], s[DL_T1], s[DL_nu2], s[DL_T2], T);
}

/* dl_oil_properties: dl_oil_props for a host, on a finalized block in the
 * temperature range. */
int dl_oil_properties(const dl_params *P, double T, double *rho0, double *beta, double *nu) {
  if (!P || !P->finalized || !rho0 || !beta || !nu) return DL_ERR_ARG;
  if (!dl_T_ok(T)) return DL_ERR_ARG;
  dl_oil_props(P, T, rho0, beta, nu);
  return DL_SUCCESS;
}

/* The property set of the model at oil temperature T (dl_oil):
 *   v(p) = va - vb p + vc/(p - p_vap) with va = (1 + p_atm/beta)/rho0, vb = 1/(rho0 beta),
 *   vc = alpha0/((1 - alpha0) rho0) (p_atm - p_vap); mu = rho0 nu;
 *   dp_tr scales with rho nu^2 (the laminar blend) from T_stated, and the gas constant
 *   with T from T_oil. */
void dl_oil_at(const dl_params *P, double T, dl_oil *o) {
  const double *s = P->s;
  double rho0, beta, nu;
  dl_oil_props(P, T, &rho0, &beta, &nu);
  o->vb = 1.0 / (rho0 * beta);
  o->va = (1.0 + s[DL_p_atm] / beta) / rho0;
  o->vc = s[DL_alpha0] / ((1.0 - s[DL_alpha0]) * rho0) * (s[DL_p_atm] - s[DL_p_vap]);
  o->mu = rho0 * nu;
  o->dp_scale = (rho0 * nu * nu) / (P->rho_st * P->nu_st * P->nu_st);
  o->gas_scale = T / s[DL_T_oil];
}

/* Oil mass a node holds at pressure p with the oil properties o in the
 * geometric volume V, of which Vgas is free gas (gas nodes):
 *   liquid node: (V + Vw (p - pa)) / v(p);  gas node: (V - Vgas) / v(p) (0 if V <= Vgas).
 * The reference masses (finalize, at T_oil) and dl_node_mass_at both take it from here. */
double dl_node_mass_of(const dl_params *P, const dl_oil *o, int i, double p, double V, double Vgas) {
  const dl_node *nd = &P->nodes[i];
  double vs = dl_spec_volume(P, o, p);
  if (nd->has_gas) {
    double vo = V - Vgas;
    return vo > 0.0 ? vo / vs : 0.0;
  }
  return (V + nd->V0 * nd->c_wall * (p - P->s[DL_p_atm])) / vs;
}

/* Oil mass a node holds at pressure p and extension x with the oil properties o
 * (P->oil: at T_oil): V = V0 + dV/dx x, the gas volume of the node's polytropic
 * charge (C/p)^(1/n), C scaled with the gas temperature (o->gas_scale). */
double dl_node_mass_at(const dl_params *P, const dl_oil *o, int i, double p, double x) {
  const dl_node *nd = &P->nodes[i];
  double V = nd->V0 + nd->dVdx * x;
  double vg = nd->has_gas ? dl_gas_volume(P->gas_C[i] * o->gas_scale, p, P->s[DL_gas_n]) : 0.0;
  return dl_node_mass_of(P, o, i, p, V, vg);
}
