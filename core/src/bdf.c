/* SPDX-License-Identifier: Apache-2.0 */
/*
 * bdf.c: the BDF integrator, solver_method 2.
 *
 * Variable-order (1..DL_BDF_QMAX = 4), variable-step backward differentiation formulas in
 * the fixed-leading-coefficient form with a Nordsieck history (Byrne &
 * Hindmarsh 1975; Jackson & Sacks-Davis 1980; Hindmarsh et al., ACM TOMS 31,
 * 2005, and the CVODE theory guide), with modified Newton on the exact Jacobian.
 *
 * History: z_j = h^j y^(j)(t_n) / j!, j = 0..q, of the polynomial through the
 * last steps.  A step from t_n to t_n + h:
 *   rescale  z_j <- eta^j z_j,  eta = h / h_z               (new step size)
 *   predict  z(0) = z A,  A_ij = binom(j, i)  (Pascal: Taylor shift by h)
 *   correct  z = z(0) + l e,  e = y_n+1 - y_n+1(0),
 * where l_0..l_q are the coefficients of
 *   Lambda(x) = (1 + x) prod_{j=2}^{q-1} (1 + x / xi_j) (1 + x / xi*),
 *   xi_j = (t_n+1 - t_n+1-j) / h,  1/xi* = sum_{k=1}^q 1/k - (1 + sum_{j=2}^{q-1} 1/xi_j),
 * so that the correction vanishes at the past mesh points and the leading
 * coefficient l_1 = sum_{k=1}^q 1/k is that of the constant-step formula
 * whatever the step history.  z_1 = h f(t_n+1, y_n+1) after the correction
 * gives the corrector equation for e with gamma = h / l_1:
 *   G(e) = gamma f(t, y(0) + e) - z_1(0) / l_1 - e = 0,
 * solved by modified Newton, M d = G, M = I - gamma_M J, e <- e + c d with
 * c = 2 / (1 + gamma/gamma_M) when M was factored at another gamma.  J and M are
 * reused across steps; M is refactored when gamma moved by more than 30 %, J is
 * evaluated anew (at the predicted state) after 20 steps, when the iteration
 * failed with an old one, or after a step in which an element opened or shut
 * (its lift left or reached 0) since J was evaluated (bdf_open_mask).  At most
 * 3 iterations; convergence when
 *   |d| min(1, R) C_q <= 0.1,   R = max(0.3 R_old, |d_m| / |d_m-1|),
 * in the weighted RMS norm of the step start (C_q below: the iteration error
 * is kept at a tenth of the error test), divergence when |d_m| > 2 |d_m-1|.
 * A failed model evaluation (negative mass, NaN) is a failed iteration.
 *
 * Local error (constant-step constants; with C'_q = 1 / ((q+1) sum_{k=1}^q 1/k)):
 *   order q:    E_q   = C'_q |e|
 *   order q-1:  E_q-1 = (q-1)! |z_q| / sum_{k=1}^{q-1} 1/k
 *   order q+1:  E_q+1 = |e - e_prev (h/h_prev)^(q+1)| / ((q+2) sum_{k=1}^{q+1} 1/k)
 * measured as RODAS4 measures its error (mass errors as pressure errors
 * through dp/dm, RMS over the states), with the weights of the step start for
 * the Newton test, the error test and the order selection alike (as CVODE
 * keeps its weights over a step).  A step passes when
 * E_q <= 1.  After q+1 steps at one order, the next step size and order are
 * the best of eta_k = 1 / ((b_k E_k)^(1/(k+1)) + 1e-6), b = 6, 6, 10 for
 * k = q-1, q, q+1; h is kept unless eta >= 1.5, and grows at most 10 times.
 * Raising the order adds z_q+1 = l_q e / (q+1); lowering it subtracts
 * z_q Phi(x), Phi = x^2 prod_{j=1}^{q-2} (x + xi_j), so that the lower-order
 * polynomial keeps y, h f and the past values.  A failed error test shrinks h
 * by eta in [0.1, 0.9] (0.2 at most from the second failure on) and, after
 * three, restarts at order 1.  Steps never pass t1: a remainder below 2 h is
 * split into two equal steps.
 * Dissipated energy: E_diss += h (P_n + P_n+1) / 2 per accepted step, P_n+1
 * the dissipated power of the last Newton iterate (within the iteration
 * tolerance of y_n+1, at t1 too), so the Newton evaluations carry the power
 * (one pressure potential per node).  A step landing on t1 evaluates the model
 * at the state there for the outputs: in full, or with S->light only what the
 * force needs (dl_model_point).
  *
 * The step is split into its parts: bdf_start (the history), bdf_predict,
 * bdf_matrix (J and the iteration matrix), bdf_newton (the corrector),
 * bdf_error_test, bdf_accept and bdf_choose (the next step size and order).
 * No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <string.h>

#define BDF_ETA_MAX 10.0

/* sum_{k=1}^q 1/k, q = 0..6 (a table: the step needs it several times) */
static const double BDF_HARM[7] = {0.0, 1.0, 1.5, 11.0 / 6.0, 25.0 / 12.0, 137.0 / 60.0, 49.0 / 20.0};
static double bdf_harmonic(int q) { return BDF_HARM[q]; }
typedef char bdf_qmax_at_most_5[(DL_BDF_QMAX >= 1 && DL_BDF_QMAX <= 5) ? 1 : -1];

/* Coefficients l_0..l_q of Lambda(x) for a step h after the steps tau[0], tau[1], ... */
static void bdf_coeffs(int q, double h, const double *tau, double *l) {
  int i, j;
  double hsum = h;
  for (i = 0; i <= DL_BDF_QMAX; ++i) l[i] = 0.0;
  l[0] = 1.0;
  l[1] = 1.0;
  if (q < 2) return;
  for (j = 2; j < q; ++j) {
    double c;
    hsum += tau[j - 2];
    c = h / hsum; /* 1 / xi_j */
    for (i = j; i >= 1; --i) l[i] += c * l[i - 1];
  }
  {
    double c = bdf_harmonic(q) - l[1]; /* 1 / xi* */
    for (i = q; i >= 1; --i) l[i] += c * l[i - 1];
  }
}

/* z_j <- eta^j z_j (and the saved correction with eta^(q+1)) */
static void bdf_rescale(dl_solver *S, double eta) {
  int i, j, n = S->n;
  double r = 1.0;
  for (j = 1; j <= S->bq; ++j) {
    r *= eta;
    for (i = 0; i < n; ++i) S->bz[j][i] *= r;
  }
  r *= eta;
  for (i = 0; i < n; ++i) S->bep[i] *= r;
  S->bh *= eta;
}

/* z <- z A (Taylor shift of the history polynomial by one step):
 *   z_j <- sum_{i=j}^q binom(i, j) z_i,
 * each new z_j a short sum of its own (not the repeated additions of Pascal's
 * triangle, whose chain of dependent additions is q(q+1)/2 long), written out
 * for each order so that every sum runs over the states as one vector loop
 * (left to right, as the sums were formed before: the same bits). */
static void bdf_predict(dl_solver *S) {
  double(*z)[DL_MAX_STATES] = S->bz;
  int i, n = S->n;
  switch (S->bq) {
  case 1:
    for (i = 0; i < n; ++i) z[0][i] = z[0][i] + z[1][i];
    break;
  case 2:
    for (i = 0; i < n; ++i) {
      z[0][i] = z[0][i] + z[1][i] + z[2][i];
      z[1][i] = z[1][i] + 2.0 * z[2][i];
    }
    break;
  case 3:
    for (i = 0; i < n; ++i) {
      z[0][i] = z[0][i] + z[1][i] + z[2][i] + z[3][i];
      z[1][i] = z[1][i] + 2.0 * z[2][i] + 3.0 * z[3][i];
      z[2][i] = z[2][i] + 3.0 * z[3][i];
    }
    break;
  case 4:
    for (i = 0; i < n; ++i) {
      z[0][i] = z[0][i] + z[1][i] + z[2][i] + z[3][i] + z[4][i];
      z[1][i] = z[1][i] + 2.0 * z[2][i] + 3.0 * z[3][i] + 4.0 * z[4][i];
      z[2][i] = z[2][i] + 3.0 * z[3][i] + 6.0 * z[4][i];
      z[3][i] = z[3][i] + 4.0 * z[4][i];
    }
    break;
  default: /* 5 (when DL_BDF_QMAX is 5) */
    for (i = 0; i < n; ++i) {
      z[0][i] = z[0][i] + z[1][i] + z[2][i] + z[3][i] + z[4][i] + z[5][i];
      z[1][i] = z[1][i] + 2.0 * z[2][i] + 3.0 * z[3][i] + 4.0 * z[4][i] + 5.0 * z[5][i];
      z[2][i] = z[2][i] + 3.0 * z[3][i] + 6.0 * z[4][i] + 10.0 * z[5][i];
      z[3][i] = z[3][i] + 4.0 * z[4][i] + 10.0 * z[5][i];
      z[4][i] = z[4][i] + 5.0 * z[5][i];
    }
    break;
  }
}

/* Lower the order by one after a step: z_k -= phi_k z_q, Phi as in the header */
static void bdf_lower_order(dl_solver *S) {
  int i, j, k, n = S->n, q = S->bq;
  double phi[DL_BDF_QMAX + 1], hsum = 0.0;
  for (k = 0; k <= DL_BDF_QMAX; ++k) phi[k] = 0.0;
  phi[2] = 1.0; /* x^2 */
  for (j = 1; j <= q - 2; ++j) {
    double xi;
    hsum += S->btau[j - 1];
    xi = hsum / S->bh;
    for (k = j + 2; k >= 1; --k) phi[k] = phi[k - 1] + xi * phi[k];
    phi[0] = xi * phi[0];
  }
  for (k = 2; k < q; ++k)
    for (i = 0; i < n; ++i) S->bz[k][i] -= phi[k] * S->bz[q][i];
  for (i = 0; i < n; ++i) S->bz[q][i] = 0.0;
  S->bq = q - 1;
}

/* Error scale of each state (the RODAS4 norm): mass errors as pressure errors
 * through dp/dm, against atol_p + rtol max|p|; z and T as in dl_solver_advance.
 * The step passes the start values themselves as p1/y1. */
static void bdf_scales(const dl_solver *S, double zscale, const double *p1, const double *y1,
                       double *w) {
  int i, n = S->n, N = S->P->n_nodes;
  for (i = 0; i < n; ++i) {
    if (i < N)
      w[i] = S->bdpdm[i] / (S->atol_p + S->rtol * fmax(fabs(S->last.p[i]), fabs(p1[i])));
    else if (i == N)
      w[i] = 1.0 / (zscale + S->rtol * fmax(fabs(S->y[i]), fabs(y1[i])));
    else
      w[i] = 1.0 / (0.01 + S->rtol * 1e-3 * fabs(y1[i]));
  }
}

static const double BDF_INV_N[] = {0.0, 1.0, 0.5, 1.0 / 3.0, 0.25, 0.2, 1.0 / 6.0, 1.0 / 7.0, 1.0 / 8.0};
/* 1/n for every state count n up to DL_MAX_STATES (compile-time check) */
typedef char bdf_inv_n_covers_max_states[(sizeof BDF_INV_N / sizeof BDF_INV_N[0] >= DL_MAX_STATES + 1) ? 1 : -1];
static double bdf_norm(int n, const double *w, const double *v) {
  double s = 0.0;
  int i;
  for (i = 0; i < n; ++i) {
    double r = w[i] * v[i];
    s += r * r;
  }
  return sqrt(s * BDF_INV_N[n]);
}

/* Which elements are open (lift > 0) at a point: bit k for element k.  An
 * element that opens or shuts changes its dQ/dp by orders of magnitude, and a
 * Jacobian evaluated on the other side of that change can hide the Newton
 * iteration's error: a shut valve seen through the J of an open one gives
 * updates too small to test, so the iteration "converges" where it has not
 * (ttx25.toml at 0.05 Hz: 5.2 N off at a slow reversal, 0.12 bar in the rebound
 * chamber).  The step after such a change takes a fresh J. */
typedef char bdf_open_mask_fits[(DL_MAX_ELEMS <= 32) ? 1 : -1];
static unsigned bdf_open_mask(const dl_params *P, const dl_point *o) {
  unsigned m = 0;
  int k;
  for (k = 0; k < P->n_elems; ++k)
    if (o->lift[k] > 0.0) m |= 1u << k;
  return m;
}

/* Factor M = I - gamma J from the held J */
static int bdf_setup(dl_solver *S, double gamma) {
  S->n_lu++;
  S->bgm = gamma;
  S->bcrate = 1.0;
  return dl_w_factor(S->n, S->bnb, gamma, S->bJ, S->bM, S->bpiv, S->bwd);
}

/* Start (or restart after an outside change of y): order 1, z_1 = h f */
static int bdf_start(dl_solver *S, const double xc[4], const double vc[4], double a) {
  const dl_params *P = S->P;
  const int n = S->n, N = P->n_nodes;
  double x0 = dl_poly(xc, 0.0), v0 = dl_poly(vc, 0.0), f0[DL_MAX_STATES];
  dl_point o0;
  int i, rc;
  rc = dl_model_eval(P, x0, v0, a, S->y, f0, &o0, S->bJ, NULL, NULL, S->bdpdm);
  S->n_rhs++;
  S->n_jac++;
  if (rc) return rc;
  S->bnb = dl_coupled_size(n, N, S->bJ);
  S->bjvalid = 1;
  S->bnj = 0;
  S->bjopen = bdf_open_mask(P, &o0);
  S->bgm = 0.0;
  if (!(S->h > 0.0)) S->h = 1e-5;
  S->bh = S->h;
  memset(S->bz, 0, sizeof(S->bz));
  for (i = 0; i < n; ++i) {
    S->bz[0][i] = S->y[i];
    S->bz[1][i] = S->bh * f0[i];
  }
  for (i = 0; i < DL_BDF_QMAX; ++i) S->btau[i] = S->bh;
  memset(S->bep, 0, sizeof(S->bep));
  S->bep_ok = 0;
  S->bq = 1;
  S->bqwait = 2;
  S->bcrate = 1.0;
  S->cvalid = 1;
  S->cserial = P->serial;
  S->cx = NAN; /* RODAS4 must not reuse Fc/Jc */
  return DL_SUCCESS;
}

/* Iteration matrix: a new J (at the predicted state y1) after 20 steps or when
 * the last one failed; a new factorization when gamma moved by more than 30 %.
 * A fresh J's model evaluation is the first Newton iterate's (*freshj). */
static int bdf_matrix(dl_solver *S, double x1, double v1, double a, const double *y1, double gamma,
                      double *F1, dl_point *o1, double *dpdm1, int *freshj) {
  const dl_params *P = S->P;
  int rc = 0;
  *freshj = 0;
  if (!S->bjvalid || S->bnj >= 20) {
    rc = dl_model_eval_power(P, x1, v1, a, y1, F1, o1, S->bJ, NULL, NULL, dpdm1, !S->nopower);
    S->n_rhs++;
    S->n_jac++;
    if (!rc) {
      S->bnb = dl_coupled_size(S->n, P->n_nodes, S->bJ);
      S->bjvalid = 1;
      S->bnj = 0;
      S->bjopen = bdf_open_mask(P, o1);
      *freshj = 1;
      S->cvalid = 1;
      S->cserial = P->serial;
      S->cx = NAN; /* RODAS4 must not reuse Fc/Jc */
      rc = bdf_setup(S, gamma);
    } else {
      S->bjvalid = 0;
    }
  } else if (!(S->bgm > 0.0) || fabs(gamma / S->bgm - 1.0) > 0.3) {
    rc = bdf_setup(S, gamma);
  }
  return rc;
}

/* Modified Newton on G(e) = gamma f(y(0) + e) - z_1(0)/l_1 - e (header): at most
 * 3 iterations from e = 0, y1 = y(0); returns 1 when converged, with e, y1 and
 * F1, *o1, dpdm1 at the last evaluated iterate; *rcp a failed evaluation. */
static int bdf_newton(dl_solver *S, double x1, double v1, double a, double gamma, double il1,
                      double Cq, const double *w, int freshj, double *e, double *y1, double *F1,
                      dl_point *o1, double *dpdm1, int *rcp) {
  const dl_params *P = S->P;
  const int n = S->n, N = P->n_nodes;
  double d[DL_MAX_STATES], del, delp = 0.0;
  int m, i, rc = 0;
  for (m = 0; m < 3; ++m) {
    double c = 2.0 / (1.0 + gamma / S->bgm);
    if (!(m == 0 && freshj)) {
      rc = dl_model_eval_power(P, x1, v1, a, y1, F1, o1, NULL, NULL, NULL, dpdm1, !S->nopower);
      S->n_rhs++;
      if (rc) break;
    }
    S->n_newton++;
    for (i = 0; i < n; ++i) d[i] = gamma * F1[i] - S->bz[1][i] * il1 - e[i];
    dl_w_solve(n, S->bnb, S->bM, S->bpiv, S->bwd, d);
    if (gamma != S->bgm)
      for (i = 0; i < n; ++i) d[i] *= c;
    for (i = 0; i < n; ++i) {
      e[i] += d[i];
      y1[i] = S->bz[0][i] + e[i];
    }
    del = bdf_norm(n, w, d);
    if (!isfinite(del)) {
      rc = DL_ERR_INPUT;
      break;
    }
    for (i = 0; i < N; ++i)
      if (!(y1[i] > 0.0)) rc = DL_ERR_INPUT;
    if (rc) break;
    if (m > 0) S->bcrate = fmax(0.3 * S->bcrate, del / delp);
    if (del * fmin(1.0, S->bcrate) * Cq <= 0.1) {
      *rcp = 0;
      return 1;
    }
    if (m > 0 && del > 2.0 * delp) break;
    delp = del;
  }
  *rcp = rc;
  return 0;
}

/* Local error test at order q (errn = C'_q |e|): on failure the history is
 * restored, h shrinks by eta in [0.1, 0.9] (0.2 from the second failure), and
 * after three failures the order drops to 1.  Returns 1 when the step passes. */
static int bdf_error_test(dl_solver *S, double errn, int q, double h, int *nef,
                          double zsave[][DL_MAX_STATES]) {
  double eta;
  int i;
  if (errn <= 1.0) return 1;
  memcpy(S->bz, zsave, sizeof(S->bz[0]) * (q + 1));
  S->n_rejected++;
  ++*nef;
  eta = isfinite(errn) ? 1.0 / (pow(6.0 * errn, 1.0 / (q + 1)) + 1e-6) : 0.1;
  eta = fmax(0.1, fmin(eta, *nef >= 2 ? 0.2 : 0.9));
  if (*nef >= 3 && q > 1) {
    /* restart at order 1 from the value and slope at t */
    for (i = 2; i <= q; ++i) memset(S->bz[i], 0, sizeof(double) * S->n);
    S->bq = 1;
    S->bep_ok = 0;
  }
  S->bqwait = S->bq + 1;
  S->h = eta * h;
  return 0;
}

/* Accept: z = z(0) + l e, the step into the history, the outputs at the new
 * point (at t1 the model at the state there: in full, or with S->light the
 * force's outputs alone, dl_model_point) */
static int bdf_accept(dl_solver *S, const double *l, const double *e, int q, double h, double t,
                      double t1, int last, double x1, double v1, double a, double *F1, dl_point *o1,
                      const double *dpdm1) {
  const dl_params *P = S->P;
  const int n = S->n, N = P->n_nodes;
  const double P_end = o1->P_diss; /* the last Newton iterate's power */
  int i, j, rc;
  for (j = 0; j <= q; ++j)
    for (i = 0; i < n; ++i) S->bz[j][i] += l[j] * e[i];
  for (j = DL_BDF_QMAX - 1; j > 0; --j) S->btau[j] = S->btau[j - 1];
  S->btau[0] = h;
  S->t = last ? t1 : t + h;
  memcpy(S->y, S->bz[0], sizeof(double) * n);
  S->last_light = 0;
  if (last) {
    /* the output at t1 is the model at the state at t1 (light: the force's
     * outputs only; F1 then keeps the last iterate's rates) */
    if (S->light) {
      rc = dl_model_point(P, x1, v1, a, S->y, o1);
      S->last_light = 1;
    } else {
      rc = dl_model_eval_power(P, x1, v1, a, S->y, F1, o1, NULL, NULL, NULL, NULL, !S->nopower);
    }
    S->n_rhs++;
    if (rc) return rc;
  }
  memcpy(S->f, F1, sizeof(double) * n);
  /* dissipated energy: the trapezoid over the step, the power at its end from
   * the last Newton iterate (within the iteration tolerance of y_n+1), at t1
   * too: E_diss is the same whichever outputs a step end forms */
  S->E_diss += 0.5 * h * (S->P_last + P_end);
  S->P_last = P_end;
  S->last = *o1;
  if (o1->p_min < S->p_min) S->p_min = o1->p_min;
  if (o1->cavitation) S->cavitated = 1;
  S->n_steps++;
  S->bnj++;
  memcpy(S->bdpdm, dpdm1, sizeof(double) * N); /* the weights of the next step */
  return DL_SUCCESS;
}

/* Next step size and order after an accepted step (header): after q+1 steps
 * at one order and no failure in this step, the best of eta_{q-1}, eta_q,
 * eta_{q+1}; h kept unless eta >= 1.5, at most BDF_ETA_MAX. */
static void bdf_choose(dl_solver *S, int q, const double *l, const double *e, const double *w,
                       double errn, double h, int cut, int failed) {
  const int n = S->n;
  double eta = 1.0, eta_q, eta_lo = 0.0, eta_hi = 0.0;
  int qn = q, i;
  if (--S->bqwait <= 0 && !failed) {
    const double *ws = w; /* the weights of the step's error test */
    eta_q = 1.0 / (pow(6.0 * errn, 1.0 / (q + 1)) + 1e-6);
    if (q > 1) {
      double fq = 1.0, Eql;
      int k;
      for (k = 2; k < q; ++k) fq *= k; /* (q-1)! */
      Eql = fq * bdf_norm(n, ws, S->bz[q]) / bdf_harmonic(q - 1);
      eta_lo = 1.0 / (pow(6.0 * Eql, 1.0 / q) + 1e-6);
    }
    if (q < DL_BDF_QMAX && S->bep_ok) {
      double dd[DL_MAX_STATES], Eqh;
      for (i = 0; i < n; ++i) dd[i] = e[i] - S->bep[i];
      Eqh = bdf_norm(n, ws, dd) / ((q + 2) * bdf_harmonic(q + 1));
      eta_hi = 1.0 / (pow(10.0 * Eqh, 1.0 / (q + 2)) + 1e-6);
    }
    eta = eta_q;
    if (eta_lo > eta) {
      eta = eta_lo;
      qn = q - 1;
    }
    if (eta_hi > eta) {
      eta = eta_hi;
      qn = q + 1;
    }
    if (eta < 1.5) {
      eta = 1.0;
      qn = q;
    }
    if (eta > BDF_ETA_MAX) eta = BDF_ETA_MAX;
    if (qn > q) {
      for (i = 0; i < n; ++i) S->bz[q + 1][i] = l[q] * e[i] / (q + 1);
      S->bq = q + 1;
    } else if (qn < q) {
      bdf_lower_order(S);
    }
    S->bqwait = S->bq + 1;
  }
  /* the correction of this step, for the next order-raise estimate */
  if (S->bq == q) {
    memcpy(S->bep, e, sizeof(double) * n);
    S->bep_ok = 1;
  } else S->bep_ok = 0;
  /* a step cut short to land on t1 does not shrink the next one */
  S->h = cut ? fmax(S->h, h * eta) : h * eta;
}

/* One BDF integration from S->t to t1 (see the header) */
int dl_bdf_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a,
                   double zscale) {
  const dl_params *P = S->P;
  const int n = S->n, N = P->n_nodes;
  const double t0seg = S->t;
  long guard = 0;
  int nef = 0, ncf = 0, i, rc;
  double zsave[DL_BDF_QMAX + 1][DL_MAX_STATES];

  if (S->bq > 0 && memcmp(S->y, S->bz[0], sizeof(double) * n) != 0) S->bq = 0;
  if (S->bq == 0 && (rc = bdf_start(S, xc, vc, a)) != 0) return rc;
  if (!S->cvalid || S->cserial != P->serial) S->bjvalid = 0; /* the model changed */

  while (S->t < t1) {
    const double t = S->t, rem = t1 - t;
    double h = S->h, gamma, l[DL_BDF_QMAX + 1], l1, il1, Cq, tau1, x1, v1;
    double y1[DL_MAX_STATES], e[DL_MAX_STATES], F1[DL_MAX_STATES], w[DL_MAX_STATES];
    double errn, dpdm1[DL_MAX_NODES];
    int last = 0, cut = 0, q = S->bq, conv = 0, freshj = 0;
    dl_point o1;

    if (++guard > 5000000L) return DL_ERR_STEP;
    if (h >= rem || t + 1.05 * h >= t1) {
      cut = h > rem;
      h = rem;
      last = 1;
    } else if (t + 2.0 * h > t1) {
      h = 0.5 * rem;
      cut = 1;
    }
    if (h <= 1e-15 * (fabs(t) + 1.0)) return DL_ERR_STEP;
    tau1 = last ? t1 - t0seg : (t + h) - t0seg;
    x1 = dl_poly(xc, tau1);
    v1 = dl_poly(vc, tau1);

    /* predict */
    if (h != S->bh) bdf_rescale(S, h / S->bh);
    memcpy(zsave, S->bz, sizeof(S->bz[0]) * (q + 1));
    bdf_predict(S);
    bdf_coeffs(q, h, S->btau, l);
    l1 = l[1];
    il1 = 1.0 / l1;
    gamma = h * il1;
    Cq = il1 / (q + 1);
    /* weights of the Newton test and of the error test: the step start's scales */
    bdf_scales(S, zscale, S->last.p, S->y, w);

    /* correct */
    rc = 0;
    memset(e, 0, sizeof(double) * n);
    memcpy(y1, S->bz[0], sizeof(double) * n);
    for (i = 0; i < N; ++i)
      if (!(y1[i] > 0.0)) rc = DL_ERR_INPUT;
    if (!rc) rc = bdf_matrix(S, x1, v1, a, y1, gamma, F1, &o1, dpdm1, &freshj);
    if (!rc) conv = bdf_newton(S, x1, v1, a, gamma, il1, Cq, w, freshj, e, y1, F1, &o1, dpdm1, &rc);
    /* an element opened or shut since J was evaluated: the next step takes a fresh J */
    if (conv && !freshj && bdf_open_mask(P, &o1) != S->bjopen) S->bjvalid = 0;
    if (!conv) {
      /* convergence failure: a fresh J at the same h, else a quarter of h */
      memcpy(S->bz, zsave, sizeof(S->bz[0]) * (q + 1));
      S->n_rejected++;
      if (++ncf > 50) return DL_ERR_STEP;
      if (!freshj && S->bjvalid && !rc) {
        S->bjvalid = 0;
        continue;
      }
      S->bjvalid = 0;
      S->h = 0.25 * h;
      S->bqwait = q + 1;
      continue;
    }

    /* local error test, the RODAS4 norm at the new point */
    errn = Cq * bdf_norm(n, w, e); /* the step start's weights, as CVODE keeps them */
    if (!bdf_error_test(S, errn, q, h, &nef, zsave)) continue;

    rc = bdf_accept(S, l, e, q, h, t, t1, last, x1, v1, a, F1, &o1, dpdm1);
    if (rc) return rc;
    bdf_choose(S, q, l, e, w, errn, h, cut, nef != 0 || ncf != 0);
    nef = 0;
    ncf = 0;
  }
  S->x = dl_poly(xc, t1 - t0seg);
  S->v = dl_poly(vc, t1 - t0seg);
  S->a = a;
  return DL_SUCCESS;
}
