/* SPDX-License-Identifier: Apache-2.0 */
/*
 * cosim.c: one co-simulation step from a host's sampled inputs (the FMUs and
 * the Python Solver step through it): builds the input polynomials from the
 * host's x, v and the Taylor coefficients it gave, keeps x (and v) continuous
 * by spreading the host's mismatch over the step, and advances the solver.
 * See dl_solver_cosim_step in damperlab.h; dl_solver_cosim_steps takes many
 * steps in one call.  No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>

int dl_solver_cosim_step(dl_solver *S, double t1, double x, double v, double a,
                         const double *dx, int dx_mask, const double *dv, int dv_mask) {
  double xc[4], vc[4], h;
  int rc, k;
  if (!S) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  if (!dx) dx_mask = 0;
  if (!dv) dv_mask = 0;
  h = t1 - S->t;
  if (!(h >= 0.0)) return DL_ERR_ARG;
  if (h == 0.0) return DL_SUCCESS;
  vc[0] = v;
  for (k = 0; k < 3; ++k) vc[k + 1] = (dv_mask >> k & 1) ? dv[k] : 0.0;
  /* the host gave dv/dt only: the higher terms from the cubic through the given
   * (v, dv/dt) at the last step start and at this one (Hermite) */
  if ((dv_mask & 1) && !(dv_mask & 6) && S->have_dv_prev && S->h_prev > 0) {
    double hp = S->h_prev;
    double r1 = (S->v_prev - v + dv[0] * hp) / (hp * hp), r2 = (S->dv_prev - dv[0]) / hp;
    vc[2] = 3.0 * r1 + r2;
    vc[3] = (r2 + 2.0 * r1) / hp;
  }
  /* v is the rate of x: a coefficient of x the host did not give is the integral of v's */
  xc[0] = x;
  xc[1] = (dx_mask & 1) ? dx[0] : vc[0];
  xc[2] = (dx_mask & 2) ? dx[1] : vc[1] / 2.0;
  /* a cubic x cannot carry v's cubic term (vc[3] tau^4 / 4): its share is folded into
   * xc[3] so that x(t1) is the integral of v; the rate error then averages to zero */
  xc[3] = (dx_mask & 4) ? dx[2] : vc[2] / 3.0 + vc[3] * h / 4.0;
  /* keep x continuous: spread the host's x mismatch over this step as a rate */
  if (S->have_step) {
    double e = xc[0] - S->x;
    xc[0] = S->x;
    xc[1] += e / h;
  }
  /* with dv/dt given, v's mismatch is the extrapolation error of the last step
   * (tiny): spread it too, so v is continuous and the step start is the last
   * step's end point, whose model evaluation and Jacobian are reused */
  if (S->have_step && (dv_mask & 1) && !(dv_mask & DL_COSIM_V_EXACT)) {
    double e = vc[0] - S->v;
    vc[0] = S->v;
    vc[1] += e / h;
  }
  rc = dl_solver_advance(S, t1, xc, vc, a);
  if (rc) return rc;
  S->xd_end = dl_dpoly(xc, h);
  S->vd_end = dl_dpoly(vc, h);
  S->have_dv_prev = dv_mask & 1;
  S->dv_prev = (dv_mask & 1) ? dv[0] : 0.0;
  S->v_prev = v;
  S->h_prev = h;
  S->have_step = 1;
  return DL_SUCCESS;
}

int dl_solver_cosim_steps(dl_solver *S, int m, const double *t1, const double *x,
                          const double *v, const double *a, const double *dx, int dx_mask,
                          const double *dv, int dv_mask, dl_outputs *out) {
  int k, rc = DL_SUCCESS, light;
  if (!S || !t1 || !x || !v || !out || m < 0) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  out->failed_index = -1;
  light = S->light;
  S->light = dl_outputs_light(out); /* the step ends form only what out keeps */
  for (k = 0; k < m; ++k) {
    rc = dl_solver_cosim_step(S, t1[k], x[k], v[k], a ? a[k] : 0.0, dx ? dx + 3 * (size_t)k : NULL,
                              dx_mask, dv ? dv + 3 * (size_t)k : NULL, dv_mask);
    if (rc) {
      out->failed_index = k;
      break;
    }
    dl_outputs_store(S->P, out, (size_t)k, &S->last, S->E_diss);
  }
  S->light = light;
  out->p_min = S->p_min;
  out->n_steps = S->n_steps;
  out->n_rejected = S->n_rejected;
  out->n_rhs = S->n_rhs;
  out->n_jac = S->n_jac;
  return rc;
}
