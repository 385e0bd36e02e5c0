/*
 * solver.c: the stiff, adaptive, error-controlled integrator.
 *
 * Methods: RODAS4 (default, see below) and the L-stable Rosenbrock pair of
 * order 2(3) of Shampine & Reichelt
 * ("The MATLAB ODE suite", SIAM J. Sci. Comput. 18, 1997), with the exact
 * Jacobian from the model, the time derivative from the input polynomials,
 * and an embedded third-order error estimate:
 *   W  = I - h d J,  d = 1/(2 + sqrt 2),  e32 = 6 + sqrt 2
 *   k1 = W^-1 (F0 + h d T)
 *   F1 = f(t + h/2, y + h k1/2),      k2 = W^-1 (F1 - k1) + k1
 *   y1 = y + h k2,  F2 = f(t + h, y1)
 *   k3 = W^-1 (F2 - e32 (k2 - F1) - 2 (k1 - F0) + h d T)
 *   err = h/6 (k1 - 2 k2 + k3)
 * The error of the mass states is measured as the pressure error it causes
 * (dp/dm e_m), against atol_p + rtol |p|, in the RMS norm over the states
 * (as CVODE and RADAU5 do); the step size follows Gustafsson's predictive
 * controller (as in Hairer's RODAS).  Steps land exactly on t1.  The end point of a
 * step is evaluated with its Jacobian, which the next step reuses (two model
 * evaluations per step).
 * No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <string.h>

#define RB_D 0.29289321881345248  /* 1/(2+sqrt(2)) */
#define RB_E32 7.4142135623730950 /* 6+sqrt(2) */

/* RODAS4 (Hairer & Wanner, Solving ODEs II, 2nd ed., sect. IV.7): stiffly
 * accurate, L-stable, order 4 with an embedded order-3 solution, in the form
 *   (I - h g J) K_i = h g [f(t + a_i h, y + sum_j A_ij K_j) + sum_j C_ij/h K_j + h g_i f_t]
 *   y1 = y + sum_j M_j K_j = Y_6 + K_6,   err = K_6,   g = 1/4. */
#define R4_S 6
static const double R4_G = 0.25;
static const double R4_ALPHA[R4_S] = {0.0, 0.386, 0.210, 0.630, 1.0, 1.0};
static const double R4_GAM[R4_S] = {0.25, -0.1043, 0.1035, -0.3620000000000023e-01, 0.0, 0.0};
static const double R4_A[R4_S][R4_S] = {
    {0}, {1.544},
    {0.9466785280815826, 0.2557011698983284},
    {3.314825187068521, 2.896124015972201, 0.9986419139977817},
    {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950},
    {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 1.0}};
static const double R4_C[R4_S][R4_S] = {
    {0}, {-5.6688},
    {-2.430093356833875, -0.2063599157091915},
    {-0.1073529058151375, -9.594562251023355, -20.47028614809616},
    {7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160},
    {8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054}};

/* LU factorisation with partial pivoting of the n x n row-major matrix A.
 * The diagonal of U is stored as its reciprocal: the solves then multiply
 * (one division per column here instead of one per row in every solve). */
static int lu_factor(int n, double *A, int *piv) {
  int i, j, k;
  for (k = 0; k < n; ++k) {
    int p = k;
    double amax = fabs(A[k * n + k]), r;
    for (i = k + 1; i < n; ++i)
      if (fabs(A[i * n + k]) > amax) { amax = fabs(A[i * n + k]); p = i; }
    if (!(amax > 0.0) || !isfinite(amax)) return DL_ERR_SINGULAR;
    piv[k] = p;
    if (p != k)
      for (j = 0; j < n; ++j) { double t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
    r = 1.0 / A[k * n + k];
    for (i = k + 1; i < n; ++i) {
      double l = A[i * n + k] * r;
      A[i * n + k] = l;
      for (j = k + 1; j < n; ++j) A[i * n + j] -= l * A[k * n + j];
    }
    A[k * n + k] = r;
  }
  return DL_SUCCESS;
}

static void lu_solve(int n, const double *A, const int *piv, double *b) {
  int i, j;
  for (i = 0; i < n; ++i) {
    int p = piv[i];
    if (p != i) { double t = b[i]; b[i] = b[p]; b[p] = t; }
    for (j = 0; j < i; ++j) b[i] -= A[i * n + j] * b[j];
  }
  for (i = n - 1; i >= 0; --i) {
    for (j = i + 1; j < n; ++j) b[i] -= A[i * n + j] * b[j];
    b[i] *= A[i * n + i];
  }
}

/* The iteration matrix W = I - h g J in blocks: the model couples the node masses
 * among themselves, while the friction state z and the oil temperature T have only
 * their diagonal Jacobian entry (dl_model_eval fills no coupling terms for them).
 * W is then the leading nb x nb block (LU-factored, row-major with leading
 * dimension nb) and the reciprocals wd[i] of the diagonal entries i >= nb.  The
 * solve is exactly the full LU's: partial pivoting never picks a zero row and the
 * zero blocks add exact zeros.  coupled_size() falls back to nb = n if a Jacobian
 * ever has an entry outside those blocks. */
static int coupled_size(int n, int N, const double *J) {
  int i, j;
  for (i = 0; i < n; ++i)
    for (j = (i < N ? N : 0); j < n; ++j)
      if (j != i && J[i * n + j] != 0.0) return n;
  return N;
}

static int w_factor(int n, int nb, double hg, const double *J, double *W, int *piv, double *wd) {
  int i, j;
  for (i = 0; i < nb; ++i)
    for (j = 0; j < nb; ++j) W[i * nb + j] = (i == j ? 1.0 : 0.0) - hg * J[i * n + j];
  for (i = nb; i < n; ++i) {
    double d = 1.0 - hg * J[i * n + i];
    if (!(fabs(d) > 0.0) || !isfinite(d)) return DL_ERR_SINGULAR;
    wd[i] = 1.0 / d;
  }
  return lu_factor(nb, W, piv);
}

static void w_solve(int n, int nb, const double *W, const int *piv, const double *wd, double *b) {
  int i;
  lu_solve(nb, W, piv, b);
  for (i = nb; i < n; ++i) b[i] *= wd[i];
}

/* Input polynomial p(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 and p'(tau). */
static double poly(const double c[4], double tau) { return c[0] + tau * (c[1] + tau * (c[2] + tau * c[3])); }
static double dpoly(const double c[4], double tau) { return c[1] + tau * (2.0 * c[2] + 3.0 * tau * c[3]); }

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
  S->x = x0; S->v = v0; S->a = 0.0;
  S->rtol = rtol; S->atol_p = atol_p;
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

int dl_solver_output(const dl_solver *S, dl_point *out) {
  if (!S || !out) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  *out = S->last;
  return DL_SUCCESS;
}

int dl_solver_stats(const dl_solver *S, long counts[4]) {
  if (!S || !counts) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  counts[0] = S->n_steps; counts[1] = S->n_rejected; counts[2] = S->n_rhs; counts[3] = S->n_jac;
  return DL_SUCCESS;
}

/* ---- BDF (solver_method 2) ------------------------------------------------
 *
 * Variable-order (1..5), variable-step backward differentiation formulas in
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
 * evaluated anew (at the predicted state) after 20 steps or when the
 * iteration failed with an old one.  At most 3 iterations; convergence when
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
 */
#define BDF_ETA_MAX 10.0

/* sum_{k=1}^q 1/k, q = 0..6 (a table: the step needs it several times) */
static const double BDF_HARM[DL_BDF_QMAX + 2] = {0.0, 1.0, 1.5, 11.0 / 6.0, 25.0 / 12.0, 137.0 / 60.0, 49.0 / 20.0};
static double bdf_harmonic(int q) { return BDF_HARM[q]; }

/* Coefficients l_0..l_q of Lambda(x) for a step h after the steps tau[0], tau[1], ... */
static void bdf_coeffs(int q, double h, const double *tau, double *l) {
  int i, j;
  double hsum = h;
  for (i = 0; i <= DL_BDF_QMAX; ++i) l[i] = 0.0;
  l[0] = 1.0; l[1] = 1.0;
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
 * triangle, whose chain of dependent additions is q(q+1)/2 long) */
static const double BDF_BINOM[DL_BDF_QMAX + 1][DL_BDF_QMAX + 1] = {
    {1}, {1, 1}, {1, 2, 1}, {1, 3, 3, 1}, {1, 4, 6, 4, 1}, {1, 5, 10, 10, 5, 1}};
static void bdf_predict(dl_solver *S) {
  int i, j, k, n = S->n, q = S->bq;
  for (i = 0; i < n; ++i) {
    double z[DL_BDF_QMAX + 1];
    for (j = 0; j <= q; ++j) z[j] = S->bz[j][i];
    for (j = 0; j < q; ++j) {
      double s = z[j];
      for (k = j + 1; k <= q; ++k) s += BDF_BINOM[k][j] * z[k];
      S->bz[j][i] = s;
    }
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
  for (i = 0; i < n; ++i) { double r = w[i] * v[i]; s += r * r; }
  return sqrt(s * BDF_INV_N[n]);
}

/* Factor M = I - gamma J from the held J */
static int bdf_setup(dl_solver *S, double gamma) {
  S->n_lu++;
  S->bgm = gamma;
  S->bcrate = 1.0;
  return w_factor(S->n, S->bnb, gamma, S->bJ, S->bM, S->bpiv, S->bwd);
}

/* One BDF integration from S->t to t1 (see the header above) */
static int bdf_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a,
                       double zscale) {
  const dl_params *P = S->P;
  const int n = S->n, N = P->n_nodes;
  const double t0seg = S->t;
  long guard = 0;
  int nef = 0, ncf = 0, i, rc;
  double zsave[DL_BDF_QMAX + 1][DL_MAX_STATES];

  /* start (or restart after an outside change of y): order 1, z_1 = h f */
  if (S->bq > 0 && memcmp(S->y, S->bz[0], sizeof(double) * n) != 0) S->bq = 0;
  if (S->bq == 0) {
    double x0 = poly(xc, 0.0), v0 = poly(vc, 0.0), f0[DL_MAX_STATES];
    rc = dl_model_eval(P, x0, v0, a, S->y, f0, NULL, S->bJ, NULL, NULL, S->bdpdm);
    S->n_rhs++; S->n_jac++;
    if (rc) return rc;
    S->bnb = coupled_size(n, N, S->bJ);
    S->bjvalid = 1; S->bnj = 0; S->bgm = 0.0;
    if (!(S->h > 0.0)) S->h = 1e-5;
    S->bh = S->h;
    memset(S->bz, 0, sizeof(S->bz));
    for (i = 0; i < n; ++i) { S->bz[0][i] = S->y[i]; S->bz[1][i] = S->bh * f0[i]; }
    for (i = 0; i < DL_BDF_QMAX; ++i) S->btau[i] = S->bh;
    memset(S->bep, 0, sizeof(S->bep));
    S->bep_ok = 0;
    S->bq = 1; S->bqwait = 2;
    S->bcrate = 1.0;
    S->cvalid = 1; S->cserial = P->serial; S->cx = NAN; /* RODAS4 must not reuse Fc/Jc */
  }
  if (!S->cvalid || S->cserial != P->serial) S->bjvalid = 0; /* the model changed */

  while (S->t < t1) {
    const double t = S->t, rem = t1 - t;
    double h = S->h, gamma, l[DL_BDF_QMAX + 1], l1, il1, Cq, tau1, x1, v1;
    double y1[DL_MAX_STATES], e[DL_MAX_STATES], d[DL_MAX_STATES], F1[DL_MAX_STATES], w[DL_MAX_STATES];
    double del = 0.0, delp = 0.0, errn, dpdm1[DL_MAX_NODES];
    int last = 0, cut = 0, q = S->bq, m, conv = 0, freshj = 0;
    dl_point o1;

    if (++guard > 5000000L) return DL_ERR_STEP;
    if (h >= rem || t + 1.05 * h >= t1) { cut = h > rem; h = rem; last = 1; }
    else if (t + 2.0 * h > t1) { h = 0.5 * rem; cut = 1; }
    if (h <= 1e-15 * (fabs(t) + 1.0)) return DL_ERR_STEP;
    tau1 = last ? t1 - t0seg : (t + h) - t0seg;
    x1 = poly(xc, tau1); v1 = poly(vc, tau1);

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

    /* iteration matrix: a new J after 20 steps or when the last one failed;
     * a new factorization when gamma moved by more than 30 % */
    rc = 0;
    memset(e, 0, sizeof(double) * n);
    memcpy(y1, S->bz[0], sizeof(double) * n);
    for (i = 0; i < N; ++i) if (!(y1[i] > 0.0)) rc = DL_ERR_INPUT;
    if (!rc && (!S->bjvalid || S->bnj >= 20)) {
      rc = dl_model_eval_np(P, x1, v1, a, y1, F1, &o1, S->bJ, NULL, NULL, dpdm1);
      S->n_rhs++; S->n_jac++;
      if (!rc) {
        S->bnb = coupled_size(n, N, S->bJ);
        S->bjvalid = 1; S->bnj = 0; freshj = 1;
        S->cvalid = 1; S->cserial = P->serial; S->cx = NAN; /* RODAS4 must not reuse Fc/Jc */
        rc = bdf_setup(S, gamma);
      } else {
        S->bjvalid = 0;
      }
    } else if (!rc && (!(S->bgm > 0.0) || fabs(gamma / S->bgm - 1.0) > 0.3)) {
      rc = bdf_setup(S, gamma);
    }

    for (m = 0; !rc && m < 3; ++m) {
      double c = 2.0 / (1.0 + gamma / S->bgm);
      if (!(m == 0 && freshj)) {
        rc = dl_model_eval_np(P, x1, v1, a, y1, F1, &o1, NULL, NULL, NULL, dpdm1);
        S->n_rhs++;
        if (rc) break;
      }
      S->n_newton++;
      for (i = 0; i < n; ++i) d[i] = gamma * F1[i] - S->bz[1][i] * il1 - e[i];
      w_solve(n, S->bnb, S->bM, S->bpiv, S->bwd, d);
      if (gamma != S->bgm) for (i = 0; i < n; ++i) d[i] *= c;
      for (i = 0; i < n; ++i) { e[i] += d[i]; y1[i] = S->bz[0][i] + e[i]; }
      del = bdf_norm(n, w, d);
      if (!isfinite(del)) { rc = DL_ERR_INPUT; break; }
      for (i = 0; i < N; ++i) if (!(y1[i] > 0.0)) rc = DL_ERR_INPUT;
      if (rc) break;
      if (m > 0) S->bcrate = fmax(0.3 * S->bcrate, del / delp);
      if (del * fmin(1.0, S->bcrate) * Cq <= 0.1) { conv = 1; break; }
      if (m > 0 && del > 2.0 * delp) break;
      delp = del;
    }

    if (!conv) {
      /* convergence failure: a fresh J at the same h, else a quarter of h */
      memcpy(S->bz, zsave, sizeof(S->bz[0]) * (q + 1));
      S->n_rejected++;
      if (++ncf > 50) return DL_ERR_STEP;
      if (!freshj && S->bjvalid && !rc) { S->bjvalid = 0; continue; }
      S->bjvalid = 0;
      S->h = 0.25 * h;
      S->bqwait = q + 1;
      continue;
    }

    /* local error test, the RODAS4 norm at the new point */
    errn = Cq * bdf_norm(n, w, e); /* the step start's weights, as CVODE keeps them */
    if (!(errn <= 1.0)) {
      double eta;
      memcpy(S->bz, zsave, sizeof(S->bz[0]) * (q + 1));
      S->n_rejected++;
      ++nef;
      eta = isfinite(errn) ? 1.0 / (pow(6.0 * errn, 1.0 / (q + 1)) + 1e-6) : 0.1;
      eta = fmax(0.1, fmin(eta, nef >= 2 ? 0.2 : 0.9));
      if (nef >= 3 && q > 1) {
        /* restart at order 1 from the value and slope at t */
        for (i = 2; i <= q; ++i) memset(S->bz[i], 0, sizeof(double) * n);
        S->bq = 1;
        S->bep_ok = 0;
      }
      S->bqwait = S->bq + 1;
      S->h = eta * h;
      continue;
    }

    /* accept: z = z(0) + l e */
    {
      int j;
      for (j = 0; j <= q; ++j)
        for (i = 0; i < n; ++i) S->bz[j][i] += l[j] * e[i];
      for (j = DL_BDF_QMAX - 1; j > 0; --j) S->btau[j] = S->btau[j - 1];
      S->btau[0] = h;
      S->t = last ? t1 : t + h;
      memcpy(S->y, S->bz[0], sizeof(double) * n);
      if (last) {
        /* the output at t1 is the model at the state at t1 */
        rc = dl_model_eval(P, x1, v1, a, S->y, F1, &o1, NULL, NULL, NULL, NULL);
        S->n_rhs++;
        if (rc) return rc;
      }
      memcpy(S->f, F1, sizeof(double) * n);
      S->last = o1; /* inside the interval without P_diss; at t1 complete */
      if (o1.p_min < S->p_min) S->p_min = o1.p_min;
      if (o1.cavitation) S->cavitated = 1;
      S->n_steps++;
      S->bnj++;
      memcpy(S->bdpdm, dpdm1, sizeof(double) * N); /* the weights of the next step */
    }

    /* next step size and order */
    {
      double eta = 1.0, eta_q, eta_lo = 0.0, eta_hi = 0.0;
      int qn = q;
      if (--S->bqwait <= 0 && nef == 0 && ncf == 0) {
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
        if (eta_lo > eta) { eta = eta_lo; qn = q - 1; }
        if (eta_hi > eta) { eta = eta_hi; qn = q + 1; }
        if (eta < 1.5) { eta = 1.0; qn = q; }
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
      if (S->bq == q) { memcpy(S->bep, e, sizeof(double) * n); S->bep_ok = 1; }
      else S->bep_ok = 0;
      /* a step cut short to land on t1 does not shrink the next one */
      S->h = cut ? fmax(S->h, h * eta) : h * eta;
      nef = 0; ncf = 0;
    }
  }
  /* dissipated energy: the trapezoid over the communication interval (the
   * power is evaluated at its ends only; the steps inside skip its logs) */
  S->E_diss += 0.5 * (t1 - t0seg) * (S->P_last + S->last.P_diss);
  S->P_last = S->last.P_diss;
  S->x = poly(xc, t1 - t0seg);
  S->v = poly(vc, t1 - t0seg);
  S->a = a;
  return DL_SUCCESS;
}

int dl_solver_advance(dl_solver *S, double t1, const double xc[4], const double vc[4],
                      double a) {
  const dl_params *P;
  int n, N, nb, i, rc;
  double t0seg, W[DL_MAX_STATES * DL_MAX_STATES], wd[DL_MAX_STATES], T[DL_MAX_STATES];
  double J2[DL_MAX_STATES * DL_MAX_STATES], fx2[DL_MAX_STATES], fv2[DL_MAX_STATES], dpdm2[DL_MAX_NODES];
  double F1[DL_MAX_STATES], F2[DL_MAX_STATES];
  const double *F0 = S->Fc, *J = S->Jc, *fx = S->fxc, *fv = S->fvc, *dpdm = S->dpdmc;
  double k1[DL_MAX_STATES], k2[DL_MAX_STATES], k3[DL_MAX_STATES];
  double ys[DL_MAX_STATES], yn[DL_MAX_STATES], ev[DL_MAX_STATES], K[R4_S][DL_MAX_STATES], gam;
  int piv[DL_MAX_STATES], rodas;
  double zscale, Aref = 0.0;
  long guard = 0;
  int rejected = 0;
  dl_point o2;

  if (!S || !xc || !vc) return DL_ERR_ARG;
  if (!S->initialized) return DL_ERR_STATE;
  P = S->P; n = S->n; N = P->n_nodes;
  rodas = P->s[DL_solver_method] >= 0.5;
  for (i = 0; i < 4; ++i)
    if (!isfinite(xc[i]) || !isfinite(vc[i])) return DL_ERR_INPUT;
  if (!isfinite(t1) || !isfinite(a)) return DL_ERR_INPUT;
  if (t1 < S->t) return DL_ERR_ARG;
  t0seg = S->t;
  {
    double xe = poly(xc, t1 - t0seg);
    if (xc[0] < P->s[DL_x_min] || xc[0] > P->s[DL_x_max] || xe < P->s[DL_x_min] || xe > P->s[DL_x_max])
      return DL_ERR_INPUT;
  }
  for (i = 0; i < N; ++i) if (fabs(P->nodes[i].dVdx) > Aref) Aref = fabs(P->nodes[i].dVdx);
  zscale = (P->s[DL_k_presliding] > 0) ? S->atol_p * Aref / P->s[DL_k_presliding] : 1.0;
  if (P->s[DL_solver_method] >= 1.5) return bdf_advance(S, t1, xc, vc, a, zscale);

  while (S->t < t1) {
    double t = S->t, h = S->h, rem = t1 - t, tau = t - t0seg;
    double x0 = poly(xc, tau), v0 = poly(vc, tau), xd = dpoly(xc, tau), vd = dpoly(vc, tau);
    double errn = 0.0, x2 = 0.0, v2 = 0.0;
    int last = 0, bad = 0;
    if (++guard > 5000000L) return DL_ERR_STEP;
    if (h >= rem || t + 1.05 * h >= t1) { h = rem; last = 1; }
    if (h <= 1e-15 * (fabs(t) + 1.0)) return DL_ERR_STEP;

    /* the model and Jacobian at (t, y) are those of the last accepted step's end
     * point unless the inputs jumped there or the parameters changed */
    if (!(S->cvalid && S->cserial == P->serial && fabs(S->cx - x0) <= 1e-13 &&
          fabs(S->cv - v0) <= 1e-12)) {
      rc = dl_model_eval(P, x0, v0, a, S->y, S->Fc, NULL, S->Jc, S->fxc, S->fvc, S->dpdmc);
      S->n_rhs++; S->n_jac++;
      if (rc) return rc;
      S->cvalid = 1; S->cserial = P->serial; S->cx = x0; S->cv = v0;
    }
    for (i = 0; i < n; ++i) T[i] = fx[i] * xd + fv[i] * vd;
    gam = rodas ? R4_G : RB_D;
    nb = coupled_size(n, N, J);
    if (w_factor(n, nb, h * gam, J, W, piv, wd)) { S->h = 0.25 * h; S->n_rejected++; rejected = 1; continue; }

    if (!rodas) {
      for (i = 0; i < n; ++i) k1[i] = F0[i] + h * RB_D * T[i];
      w_solve(n, nb, W, piv, wd, k1);
      for (i = 0; i < n; ++i) ys[i] = S->y[i] + 0.5 * h * k1[i];
      for (i = 0; i < N; ++i) if (!(ys[i] > 0.0)) bad = 1;
      if (!bad) {
        double th = tau + 0.5 * h;
        rc = dl_model_eval(P, poly(xc, th), poly(vc, th), a, ys, F1, NULL, NULL, NULL, NULL, NULL);
        S->n_rhs++;
        if (rc) bad = 1;
      }
      if (!bad) {
        for (i = 0; i < n; ++i) k2[i] = F1[i] - k1[i];
        w_solve(n, nb, W, piv, wd, k2);
        for (i = 0; i < n; ++i) { k2[i] += k1[i]; yn[i] = S->y[i] + h * k2[i]; }
        for (i = 0; i < N; ++i) if (!(yn[i] > 0.0)) bad = 1;
      }
    } else {
      /* RODAS4 stages; K[s] in state units */
      int st, q;
      double hg = h * R4_G, ih = 1.0 / h;
      for (i = 0; i < n; ++i) K[0][i] = F0[i] + h * R4_GAM[0] * T[i];
      w_solve(n, nb, W, piv, wd, K[0]);
      for (i = 0; i < n; ++i) K[0][i] *= hg;
      for (st = 1; st < R4_S && !bad; ++st) {
        double th = tau + R4_ALPHA[st] * h;
        memcpy(ys, S->y, sizeof(double) * n);
        for (q = 0; q < st; ++q) {
          double c = R4_A[st][q];
          for (i = 0; i < n; ++i) ys[i] += c * K[q][i];
        }
        for (i = 0; i < N; ++i) if (!(ys[i] > 0.0)) bad = 1;
        if (bad) break;
        rc = dl_model_eval(P, poly(xc, th), poly(vc, th), a, ys, F1, NULL, NULL, NULL, NULL, NULL);
        S->n_rhs++;
        if (rc) { bad = 1; break; }
        {
          double hgi = h * R4_GAM[st];
          for (i = 0; i < n; ++i) K[st][i] = F1[i] + hgi * T[i];
        }
        for (q = 0; q < st; ++q) {
          double c = R4_C[st][q] * ih; /* no division in the loop */
          for (i = 0; i < n; ++i) K[st][i] += c * K[q][i];
        }
        w_solve(n, nb, W, piv, wd, K[st]);
        for (i = 0; i < n; ++i) K[st][i] *= hg;
      }
      if (!bad) {
        for (i = 0; i < n; ++i) yn[i] = ys[i] + K[R4_S - 1][i]; /* stiffly accurate: Y_6 + K_6 */
        for (i = 0; i < N; ++i) if (!(yn[i] > 0.0)) bad = 1;
      }
    }
    if (!bad) {
      double th = last ? (t1 - t0seg) : tau + h;
      x2 = poly(xc, th); v2 = poly(vc, th);
      rc = dl_model_eval(P, x2, v2, a, yn, F2, &o2, J2, fx2, fv2, dpdm2);
      S->n_rhs++; S->n_jac++;
      if (rc) bad = 1;
    }
    if (bad) { S->h = 0.25 * h; S->n_rejected++; rejected = 1; continue; }
    if (!rodas) {
      for (i = 0; i < n; ++i)
        k3[i] = F2[i] - RB_E32 * (k2[i] - F1[i]) - 2.0 * (k1[i] - F0[i]) + h * RB_D * T[i];
      w_solve(n, nb, W, piv, wd, k3);
      for (i = 0; i < n; ++i) ev[i] = h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i]);
    } else {
      for (i = 0; i < n; ++i) ev[i] = K[R4_S - 1][i];
    }
    for (i = 0; i < n; ++i) {
      double e = ev[i], sc, r;
      if (i < N) {
        e *= dpdm[i];
        sc = S->atol_p + S->rtol * fmax(fabs(S->last.p[i]), fabs(o2.p[i]));
      } else if (i == N) {
        sc = zscale + S->rtol * fmax(fabs(S->y[i]), fabs(yn[i]));
      } else {
        sc = 0.01 + S->rtol * 1e-3 * fabs(yn[i]); /* oil temperature: 0.01 K, or 1e-3 rtol of T */
      }
      r = fabs(e) / sc;
      errn += r * r; /* RMS norm, as in CVODE and RADAU5 */
    }
    errn = sqrt(errn / n);
    if (!isfinite(errn)) { S->h = 0.25 * h; S->n_rejected++; rejected = 1; continue; }
    {
      double fac = !(errn > 0.0) ? 5.0 : rodas ? 0.9 / sqrt(sqrt(errn)) : 0.9 * pow(errn, -1.0 / 3.0);
      if (errn <= 1.0) {
        double Pd0 = S->P_last; /* FSAL: the power at the previous accepted point */
        S->t = last ? t1 : t + h;
        memcpy(S->y, yn, sizeof(double) * n);
        memcpy(S->f, F2, sizeof(double) * n);
        memcpy(S->Fc, F2, sizeof(double) * n);
        memcpy(S->Jc, J2, sizeof(double) * n * n);
        memcpy(S->fxc, fx2, sizeof(double) * n);
        memcpy(S->fvc, fv2, sizeof(double) * n);
        memcpy(S->dpdmc, dpdm2, sizeof(double) * N);
        S->cvalid = 1; S->cserial = P->serial; S->cx = x2; S->cv = v2;
        S->E_diss += 0.5 * h * (Pd0 + o2.P_diss);
        S->P_last = o2.P_diss;
        S->last = o2;
        if (o2.p_min < S->p_min) S->p_min = o2.p_min;
        if (o2.cavitation) S->cavitated = 1;
        S->n_steps++;
        /* predictive controller (Gustafsson 1994, as in Hairer's RODAS): the
         * smaller of the plain proposal and the one extrapolated from the error
         * trend of the last two accepted steps; no growth right after a rejection */
        if (S->h_acc > 0.0) {
          double ratio = errn * errn / S->err_acc;
          double fg = 0.9 * (h / S->h_acc) * (rodas ? 1.0 / sqrt(sqrt(ratio)) : pow(ratio, -1.0 / 3.0));
          if (fg < fac) fac = fg;
        }
        /* a step cut well short to land on t1 says little about the error trend
         * (at small h other error terms dominate its estimate): it does not
         * replace the history of the last full step */
        if (!(last && h < 0.9 * S->h)) {
          S->h_acc = h;
          S->err_acc = fmax(1e-2, errn);
        }
        if (rejected && fac > 1.0) fac = 1.0;
        rejected = 0;
        if (fac > 5.0) fac = 5.0;
        if (fac < 0.2) fac = 0.2;
        /* a step cut short to land on t1 must not shrink the next one */
        S->h = last ? fmax(S->h, h * fac) : h * fac;
      } else {
        if (fac < 0.2) fac = 0.2;
        if (fac > 0.9) fac = 0.9;
        S->h = h * fac;
        S->n_rejected++;
        rejected = 1;
      }
    }
  }
  S->x = poly(xc, t1 - t0seg);
  S->v = poly(vc, t1 - t0seg);
  S->a = a;
  return DL_SUCCESS;
}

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
  S->xd_end = dpoly(xc, h);
  S->vd_end = dpoly(vc, h);
  S->have_dv_prev = dv_mask & 1;
  S->dv_prev = (dv_mask & 1) ? dv[0] : 0.0;
  S->v_prev = v;
  S->h_prev = h;
  S->have_step = 1;
  return DL_SUCCESS;
}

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
