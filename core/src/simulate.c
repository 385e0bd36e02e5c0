/*
 * simulate.c: the bulk run: n input samples, a cubic Hermite input between
 * them, one solver advance per interval, every output written per sample.
 * No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <stddef.h>

int dl_simulate(const dl_params *P, int n, const double *t, const double *x, const double *v,
                const double *a, double rtol, double atol_p, dl_outputs *out) {
  dl_solver S;
  int k, i, rc, nn, ne;
  if (!P || !t || !x || !v || !out || n < 1) return DL_ERR_ARG;
  nn = P->n_nodes; ne = P->n_elems;
  out->failed_index = -1;
  for (k = 1; k < n; ++k)
    if (!(t[k] > t[k - 1])) { out->failed_index = k; return DL_ERR_INPUT; }
  rc = dl_solver_init(&S, P, t[0], x[0], v[0], rtol, atol_p);
  if (rc) { out->failed_index = 0; return rc; }
  for (k = 0; k < n; ++k) {
    dl_point o;
    if (k > 0) {
      double dt = t[k] - t[k - 1];
      double x0 = x[k - 1], x1 = x[k], v0 = v[k - 1], v1 = v[k];
      /* cubic Hermite through (x, v) at both ends; v(t) is its derivative */
      double xc[4], vc[4];
      xc[0] = x0;
      xc[1] = v0;
      xc[2] = (3.0 * (x1 - x0) / dt - 2.0 * v0 - v1) / dt;
      xc[3] = (2.0 * (x0 - x1) / dt + v0 + v1) / (dt * dt);
      vc[0] = xc[1]; vc[1] = 2.0 * xc[2]; vc[2] = 3.0 * xc[3]; vc[3] = 0.0;
      rc = dl_solver_advance(&S, t[k], xc, vc, a ? a[k] : 0.0);
      if (rc) { out->failed_index = k; break; }
    } else if (a) {
      /* first sample: include the inertia term of the given acceleration */
      dl_point o0;
      double fd[DL_MAX_STATES];
      dl_model_eval(P, x[0], v[0], a[0], S.y, fd, &o0, NULL, NULL, NULL, NULL);
      S.last = o0;
    }
    o = S.last;
    if (out->F) out->F[k] = o.F;
    /* rows of the actual node and element counts: memory per sample does not grow with the limits */
    if (out->p) for (i = 0; i < nn; ++i) out->p[(size_t)k * nn + i] = o.p[i];
    if (out->lift) for (i = 0; i < ne; ++i) out->lift[(size_t)k * ne + i] = o.lift[i];
    if (out->flow) for (i = 0; i < ne; ++i) out->flow[(size_t)k * ne + i] = o.flow[i];
    if (out->V_gas) out->V_gas[k] = o.V_gas;
    if (out->z) out->z[k] = o.z;
    if (out->F_friction) out->F_friction[k] = o.F_friction;
    if (out->P_diss) out->P_diss[k] = o.P_diss;
    if (out->E_diss) out->E_diss[k] = S.E_diss;
    if (out->oil_mass) out->oil_mass[k] = o.oil_mass;
    if (out->T) out->T[k] = o.T;
    if (out->cavitation) out->cavitation[k] = o.cavitation;
  }
  out->p_min = S.p_min;
  out->n_steps = S.n_steps;
  out->n_rejected = S.n_rejected;
  out->n_rhs = S.n_rhs;
  out->n_jac = S.n_jac;
  return rc;
}
