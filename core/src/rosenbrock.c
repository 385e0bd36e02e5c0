/* SPDX-License-Identifier: Apache-2.0 */
/*
 * rosenbrock.c: the one-step stiff integrators, solver_method 0 and 1.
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
 * Each method is a stage function (its W solves and stage evaluations, giving
 * the new state) and an error function (its embedded estimate); one loop
 * (ros_advance) does what both share: the Jacobian at the step start, the
 * end-point evaluation, the error norm, acceptance and the step-size
 * controller.  No allocation, no I/O.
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
#define R4_G 0.25
static const double R4_ALPHA[R4_S] = {0.0, 0.386, 0.210, 0.630, 1.0, 1.0};
static const double R4_GAM[R4_S] = {0.25, -0.1043, 0.1035, -0.3620000000000023e-01, 0.0, 0.0};
static const double R4_A[R4_S][R4_S] = {
    {0}, {1.544}, {0.9466785280815826, 0.2557011698983284}, {3.314825187068521, 2.896124015972201, 0.9986419139977817}, {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950}, {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 1.0}};
static const double R4_C[R4_S][R4_S] = {
    {0}, {-5.6688}, {-2.430093356833875, -0.2063599157091915}, {-0.1073529058151375, -9.594562251023355, -20.47028614809616}, {7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160}, {8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054}};

/* Work of one step: the step's inputs, the factored W, and the stage values
 * the error estimate needs. */
typedef struct {
  double tau, h; /* step start relative to the segment start, step size */
  int n, N, nb;
  const double *xc, *vc;
  double a;
  const double *F0, *T; /* f and the input time derivative at the step start */
  double W[DL_MAX_STATES * DL_MAX_STATES], wd[DL_MAX_STATES];
  int piv[DL_MAX_STATES];
  double k1[DL_MAX_STATES], k2[DL_MAX_STATES], F1[DL_MAX_STATES]; /* Rosenbrock 2(3) */
  double K[R4_S][DL_MAX_STATES];                                  /* RODAS4 */
  double ys[DL_MAX_STATES];
} ros_work;

/* A Rosenbrock method for ros_advance:
 *   stages  from y and the work's W, the new state yn (1: a stage failed)
 *   error   the embedded error vector ev, from the work and F2 = f(end point)
 *   fac     the step-size factor of an error norm, 0.9 err^(-1/(p+1))
 *   root    err ratio^(-1/(p+1)) of the predictive controller */
typedef struct {
  double gamma;
  int (*stages)(dl_solver *S, ros_work *w, double *yn);
  void (*error)(ros_work *w, const double *F2, double *ev);
  double (*fac)(double errn);
  double (*root)(double ratio);
} ros_method;

/* ---- Rosenbrock 2(3), Shampine & Reichelt ---- */
static int ros23_stages(dl_solver *S, ros_work *w, double *yn) {
  const dl_params *P = S->P;
  const int n = w->n, N = w->N;
  const double h = w->h;
  double *k1 = w->k1, *k2 = w->k2, *ys = w->ys;
  int i, rc, bad = 0;
  for (i = 0; i < n; ++i) k1[i] = w->F0[i] + h * RB_D * w->T[i];
  dl_w_solve(n, w->nb, w->W, w->piv, w->wd, k1);
  for (i = 0; i < n; ++i) ys[i] = S->y[i] + 0.5 * h * k1[i];
  for (i = 0; i < N; ++i)
    if (!(ys[i] > 0.0)) bad = 1;
  if (!bad) {
    double th = w->tau + 0.5 * h;
    rc = dl_model_eval(P, dl_poly(w->xc, th), dl_poly(w->vc, th), w->a, ys, w->F1, NULL, NULL, NULL, NULL, NULL);
    S->n_rhs++;
    if (rc) bad = 1;
  }
  if (!bad) {
    for (i = 0; i < n; ++i) k2[i] = w->F1[i] - k1[i];
    dl_w_solve(n, w->nb, w->W, w->piv, w->wd, k2);
    for (i = 0; i < n; ++i) {
      k2[i] += k1[i];
      yn[i] = S->y[i] + h * k2[i];
    }
    for (i = 0; i < N; ++i)
      if (!(yn[i] > 0.0)) bad = 1;
  }
  return bad;
}

/* err = h/6 (k1 - 2 k2 + k3),  k3 = W^-1 (F2 - e32 (k2 - F1) - 2 (k1 - F0) + h d T) */
static void ros23_error(ros_work *w, const double *F2, double *ev) {
  const int n = w->n;
  const double h = w->h;
  double k3[DL_MAX_STATES];
  int i;
  for (i = 0; i < n; ++i)
    k3[i] = F2[i] - RB_E32 * (w->k2[i] - w->F1[i]) - 2.0 * (w->k1[i] - w->F0[i]) + h * RB_D * w->T[i];
  dl_w_solve(n, w->nb, w->W, w->piv, w->wd, k3);
  for (i = 0; i < n; ++i) ev[i] = h / 6.0 * (w->k1[i] - 2.0 * w->k2[i] + k3[i]);
}

static double ros23_fac(double errn) { return 0.9 * pow(errn, -1.0 / 3.0); }
static double ros23_root(double ratio) { return pow(ratio, -1.0 / 3.0); }

/* ---- RODAS4, Hairer & Wanner ---- */
static int rodas4_stages(dl_solver *S, ros_work *w, double *yn) {
  const dl_params *P = S->P;
  const int n = w->n, N = w->N;
  const double h = w->h, hg = h * R4_G, ih = 1.0 / h;
  double(*K)[DL_MAX_STATES] = w->K, *ys = w->ys, *F1 = w->F1;
  int st, q, i, rc, bad = 0;
  /* stages; K[s] in state units */
  for (i = 0; i < n; ++i) K[0][i] = w->F0[i] + h * R4_GAM[0] * w->T[i];
  dl_w_solve(n, w->nb, w->W, w->piv, w->wd, K[0]);
  for (i = 0; i < n; ++i) K[0][i] *= hg;
  for (st = 1; st < R4_S && !bad; ++st) {
    double th = w->tau + R4_ALPHA[st] * h;
    memcpy(ys, S->y, sizeof(double) * n);
    for (q = 0; q < st; ++q) {
      double c = R4_A[st][q];
      for (i = 0; i < n; ++i) ys[i] += c * K[q][i];
    }
    for (i = 0; i < N; ++i)
      if (!(ys[i] > 0.0)) bad = 1;
    if (bad) break;
    rc = dl_model_eval(P, dl_poly(w->xc, th), dl_poly(w->vc, th), w->a, ys, F1, NULL, NULL, NULL, NULL, NULL);
    S->n_rhs++;
    if (rc) {
      bad = 1;
      break;
    }
    {
      double hgi = h * R4_GAM[st];
      for (i = 0; i < n; ++i) K[st][i] = F1[i] + hgi * w->T[i];
    }
    for (q = 0; q < st; ++q) {
      double c = R4_C[st][q] * ih; /* no division in the loop */
      for (i = 0; i < n; ++i) K[st][i] += c * K[q][i];
    }
    dl_w_solve(n, w->nb, w->W, w->piv, w->wd, K[st]);
    for (i = 0; i < n; ++i) K[st][i] *= hg;
  }
  if (!bad) {
    for (i = 0; i < n; ++i) yn[i] = ys[i] + K[R4_S - 1][i]; /* stiffly accurate: Y_6 + K_6 */
    for (i = 0; i < N; ++i)
      if (!(yn[i] > 0.0)) bad = 1;
  }
  return bad;
}

/* err = K_6 */
static void rodas4_error(ros_work *w, const double *F2, double *ev) {
  (void)F2;
  memcpy(ev, w->K[R4_S - 1], sizeof(double) * w->n);
}

static double rodas4_fac(double errn) { return 0.9 / sqrt(sqrt(errn)); }
static double rodas4_root(double ratio) { return 1.0 / sqrt(sqrt(ratio)); }

static const ros_method ROS23 = {RB_D, ros23_stages, ros23_error, ros23_fac, ros23_root};
static const ros_method RODAS4 = {R4_G, rodas4_stages, rodas4_error, rodas4_fac, rodas4_root};

/* The step loop both methods share, from S->t to t1 (see the header) */
static int ros_advance(dl_solver *S, const ros_method *M, double t1, const double xc[4],
                       const double vc[4], double a, double zscale) {
  const dl_params *P = S->P;
  const int n = S->n, N = P->n_nodes;
  const double t0seg = S->t;
  double J2[DL_MAX_STATES * DL_MAX_STATES], fx2[DL_MAX_STATES], fv2[DL_MAX_STATES], dpdm2[DL_MAX_NODES];
  double F2[DL_MAX_STATES], T[DL_MAX_STATES], yn[DL_MAX_STATES], ev[DL_MAX_STATES];
  const double *J = S->Jc, *fx = S->fxc, *fv = S->fvc, *dpdm = S->dpdmc;
  ros_work w;
  long guard = 0;
  int rejected = 0, i, rc;
  dl_point o2;

  w.n = n;
  w.N = N;
  w.xc = xc;
  w.vc = vc;
  w.a = a;
  w.F0 = S->Fc;
  w.T = T;
  while (S->t < t1) {
    double t = S->t, h = S->h, rem = t1 - t, tau = t - t0seg;
    double x0 = dl_poly(xc, tau), v0 = dl_poly(vc, tau), xd = dl_dpoly(xc, tau), vd = dl_dpoly(vc, tau);
    double errn = 0.0, x2 = 0.0, v2 = 0.0;
    int last = 0, bad = 0;
    if (++guard > 5000000L) return DL_ERR_STEP;
    if (h >= rem || t + 1.05 * h >= t1) {
      h = rem;
      last = 1;
    }
    if (h <= 1e-15 * (fabs(t) + 1.0)) return DL_ERR_STEP;

    /* the model and Jacobian at (t, y) are those of the last accepted step's end
     * point unless the inputs jumped there or the parameters changed */
    if (!(S->cvalid && S->cserial == P->serial && fabs(S->cx - x0) <= 1e-13 &&
          fabs(S->cv - v0) <= 1e-12)) {
      rc = dl_model_eval(P, x0, v0, a, S->y, S->Fc, NULL, S->Jc, S->fxc, S->fvc, S->dpdmc);
      S->n_rhs++;
      S->n_jac++;
      if (rc) return rc;
      S->cvalid = 1;
      S->cserial = P->serial;
      S->cx = x0;
      S->cv = v0;
    }
    for (i = 0; i < n; ++i) T[i] = fx[i] * xd + fv[i] * vd;
    w.tau = tau;
    w.h = h;
    w.nb = dl_coupled_size(n, N, J);
    if (dl_w_factor(n, w.nb, h * M->gamma, J, w.W, w.piv, w.wd)) {
      S->h = 0.25 * h;
      S->n_rejected++;
      rejected = 1;
      continue;
    }

    bad = M->stages(S, &w, yn);
    if (!bad) {
      double th = last ? (t1 - t0seg) : tau + h;
      x2 = dl_poly(xc, th);
      v2 = dl_poly(vc, th);
      rc = dl_model_eval(P, x2, v2, a, yn, F2, &o2, J2, fx2, fv2, dpdm2);
      S->n_rhs++;
      S->n_jac++;
      if (rc) bad = 1;
    }
    if (bad) {
      S->h = 0.25 * h;
      S->n_rejected++;
      rejected = 1;
      continue;
    }
    M->error(&w, F2, ev);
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
    if (!isfinite(errn)) {
      S->h = 0.25 * h;
      S->n_rejected++;
      rejected = 1;
      continue;
    }
    {
      double fac = !(errn > 0.0) ? 5.0 : M->fac(errn);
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
        S->cvalid = 1;
        S->cserial = P->serial;
        S->cx = x2;
        S->cv = v2;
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
          double fg = 0.9 * (h / S->h_acc) * M->root(ratio);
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
  S->x = dl_poly(xc, t1 - t0seg);
  S->v = dl_poly(vc, t1 - t0seg);
  S->a = a;
  return DL_SUCCESS;
}

int dl_ros23_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a,
                     double zscale) {
  return ros_advance(S, &ROS23, t1, xc, vc, a, zscale);
}

int dl_rodas4_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a,
                      double zscale) {
  return ros_advance(S, &RODAS4, t1, xc, vc, a, zscale);
}
