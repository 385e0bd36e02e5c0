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
  int k, rc;
  if (!P || !t || !x || !v || !out || n < 1) return DL_ERR_ARG;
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
    dl_outputs_store(P, out, (size_t)k, &o, S.E_diss);
  }
  out->p_min = S.p_min;
  out->n_steps = S.n_steps;
  out->n_rejected = S.n_rejected;
  out->n_rhs = S.n_rhs;
  out->n_jac = S.n_jac;
  return rc;
}
