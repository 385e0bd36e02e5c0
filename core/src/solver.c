/* SPDX-License-Identifier: Apache-2.0 */
/*
 * solver.c: the integrator's state and its entry points: init, output, work
 * counts, invalidation after a parameter change, and dl_solver_advance, which
 * checks the inputs and hands the interval to one method:
 *   solver_method 0  Rosenbrock 2(3), Shampine & Reichelt   (rosenbrock.c)
 *   solver_method 1  RODAS4, Hairer & Wanner (default)       (rosenbrock.c)
 *   solver_method 2  BDF orders 1-4, modified Newton         (bdf.c)
 * The linear algebra is lu.c, the co-simulation step cosim.c, the bulk run
 * simulate.c.  Every method measures the error of the mass states as the
 * pressure error it causes (dp/dm e_m), against atol_p + rtol |p|, in the RMS
 * norm over the states, and lands exactly on t1.  No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <string.h>

int dl_solver_init(dl_solver *S, const dl_params *P, double t0, double x0, double v0,
                   double rtol, double atol_p) {
  int rc;
  if (!S || !P) return DL_ERR_ARG;
  memset(S, 0, sizeof(*S));
  if (!P->finalized) return DL_ERR_STATE;
  if (!(isfinite(t0) && isfinite(x0) && isfinite(v0))) return DL_ERR_INPUT;
  if (!(rtol > 0 && rtol < 1 && atol_p > 0)) return DL_ERR_ARG;
  S->P = P;
  S->n = dl_state_count(P);
  S->t = t0;
  S->x = x0;
  S->v = v0;
  S->a = 0.0;
  S->rtol = rtol;
  S->atol_p = atol_p;
  S->h = 1e-5;
  rc = dl_model_equilibrium(P, x0, S->y);
  if (rc) return rc;
  rc = dl_model_eval(P, x0, v0, 0.0, S->y, S->f, &S->last, NULL, NULL, NULL, NULL);
  if (rc) return rc;
  S->P_last = S->last.P_diss;
  S->p_min = S->last.p_min;
  S->cavitated = S->last.cavitation;
  S->initialized = 1;
  return DL_SUCCESS;
}

/* The outputs at t: the step end's point, completed (a full model evaluation
 * at the inputs and state at t, the one a full step end makes) when the step
 * formed only the force's outputs (S->last_light). */
int dl_solver_output(const dl_solver *S, dl_point *out) {
  double f[DL_MAX_STATES];
  if (!S || !out) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  if (S->last_light) return dl_model_eval(S->P, S->x, S->v, S->a, S->y, f, out, NULL, NULL, NULL, NULL);
  *out = S->last;
  return DL_SUCCESS;
}

int dl_solver_stats(const dl_solver *S, long *counts, int n) {
  long c[DL_SOLVER_NSTATS];
  int i;
  if (!S || !counts || n < 0) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  c[0] = S->n_steps;
  c[1] = S->n_rejected;
  c[2] = S->n_rhs;
  c[3] = S->n_jac;
  c[4] = S->n_newton;
  c[5] = S->n_lu;
  if (n > DL_SOLVER_NSTATS) n = DL_SOLVER_NSTATS;
  for (i = 0; i < n; ++i) counts[i] = c[i];
  return n;
}

/* 1 when out keeps none of the outputs a light step end leaves out (lift,
 * flow, P_diss): the steps that fill it may then end light (S->light). */
int dl_outputs_light(const dl_outputs *out) { return !out->lift && !out->flow && !out->P_diss; }

void dl_outputs_store(const dl_params *P, dl_outputs *out, size_t k, const dl_point *o, double E_diss) {
  /* rows of the actual node and element counts: memory per sample does not grow with the limits */
  const int nn = P->n_nodes, ne = P->n_elems;
  int i;
  if (out->F) out->F[k] = o->F;
  if (out->p)
    for (i = 0; i < nn; ++i) out->p[k * nn + i] = o->p[i];
  if (out->lift)
    for (i = 0; i < ne; ++i) out->lift[k * ne + i] = o->lift[i];
  if (out->flow)
    for (i = 0; i < ne; ++i) out->flow[k * ne + i] = o->flow[i];
  if (out->V_gas) out->V_gas[k] = o->V_gas;
  if (out->z) out->z[k] = o->z;
  if (out->F_friction) out->F_friction[k] = o->F_friction;
  if (out->P_diss) out->P_diss[k] = o->P_diss;
  if (out->E_diss) out->E_diss[k] = E_diss;
  if (out->oil_mass) out->oil_mass[k] = o->oil_mass;
  if (out->T) out->T[k] = o->T;
  if (out->cavitation) out->cavitation[k] = o->cavitation;
}

int dl_solver_state_count(const dl_solver *S) { return (S && S->initialized) ? S->n : DL_ERR_ARG; }

/* ---- accessors for hosts (the FMU layer) ---- */
double dl_solver_time(const dl_solver *S) { return S ? S->t : NAN; }
double dl_solver_step_size(const dl_solver *S) { return S ? S->h : NAN; }
const double *dl_solver_state(const dl_solver *S) { return S ? S->y : NULL; }
const double *dl_solver_rates(const dl_solver *S) { return S ? S->f : NULL; }

int dl_solver_set_state(dl_solver *S, const double *y, int n) {
  if (!S || !y || n < 0 || n > DL_MAX_STATES) return DL_ERR_ARG;
  memcpy(S->y, y, sizeof(double) * (size_t)n);
  return DL_SUCCESS;
}

int dl_solver_set_tolerances(dl_solver *S, double rtol, double atol_p) {
  if (!S || !(rtol > 0 && rtol < 1 && atol_p > 0)) return DL_ERR_ARG;
  S->rtol = rtol;
  S->atol_p = atol_p;
  return DL_SUCCESS;
}

int dl_solver_inputs(const dl_solver *S, double *x, double *v, double *xd_end, double *vd_end) {
  if (!S) return DL_ERR_ARG;
  if (x) *x = S->x;
  if (v) *v = S->v;
  if (xd_end) *xd_end = S->xd_end;
  if (vd_end) *vd_end = S->vd_end;
  return S->have_step;
}

int dl_solver_bind(dl_solver *S, const dl_params *P) {
  if (!S) return DL_ERR_ARG;
  S->P = P;
  return DL_SUCCESS;
}

/* The cached model and Jacobian of the step start are dropped; BDF drops its
 * held Jacobian when its next advance sees cvalid = 0. */
int dl_solver_invalidate(dl_solver *S) {
  if (!S) return DL_ERR_ARG;
  S->cvalid = 0;
  return DL_SUCCESS;
}

int dl_solver_advance(dl_solver *S, double t1, const double xc[4], const double vc[4],
                      double a) {
  const dl_params *P;
  int N, i, method;
  double t0seg, zscale, Aref = 0.0;

  if (!S || !xc || !vc) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  P = S->P;
  N = P->n_nodes;
  for (i = 0; i < 4; ++i)
    if (!isfinite(xc[i]) || !isfinite(vc[i])) return DL_ERR_INPUT;
  if (!isfinite(t1) || !isfinite(a)) return DL_ERR_INPUT;
  if (t1 < S->t) return DL_ERR_ARG;
  t0seg = S->t;
  {
    double xe = dl_poly(xc, t1 - t0seg);
    if (xc[0] < P->s[DL_x_min] || xc[0] > P->s[DL_x_max] || xe < P->s[DL_x_min] || xe > P->s[DL_x_max])
      return DL_ERR_INPUT;
  }
  /* error scale of the friction state: the deflection whose force moves the
   * largest piston area's pressure by atol_p */
  for (i = 0; i < N; ++i)
    if (fabs(P->nodes[i].dVdx) > Aref) Aref = fabs(P->nodes[i].dVdx);
  zscale = (P->s[DL_k_presliding] > 0) ? S->atol_p * Aref / P->s[DL_k_presliding] : 1.0;
  /* one method per advance: solver_method 0, 1, 2 */
  method = P->s[DL_solver_method] >= 1.5 ? 2 : P->s[DL_solver_method] >= 0.5 ? 1
                                                                             : 0;
  switch (method) {
  case 2: return dl_bdf_advance(S, t1, xc, vc, a, zscale);
  case 1: return dl_rodas4_advance(S, t1, xc, vc, a, zscale);
  default: return dl_ros23_advance(S, t1, xc, vc, a, zscale);
  }
}
