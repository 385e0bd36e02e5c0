/* SPDX-License-Identifier: Apache-2.0 */
/*
 * simulate.c: the bulk run: n input samples, a cubic Hermite input between
 * them, one solver advance per interval, every output written per sample.
 * No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <stddef.h>

/* The constant target c that takes a first-order lag dT/dt = (u(t) - T)/tau
 * over an interval h to the same end value as the linear input u from u0 to
 * u1 does, whatever T at its start:
 *   c = u0 + (u1 - u0) phi(r),  phi(r) = 1/(1 - exp(-r)) - 1/r,  r = h/tau,
 * phi -> 1/2 (the interval mean) as r -> 0 (series below 1e-3) and -> 1 as
 * r -> infinity.  tau = 0 (no lag: T is the input) holds the end value u1,
 * as the bulk call holds the acceleration a[k] over the interval ending at k. */
static double lag_target(double u0, double u1, double h, double tau) {
  double r, phi;
  if (!(tau > 0.0)) return u1;
  r = h / tau;
  phi = (r < 1e-3) ? 0.5 + r / 12.0 - r * r * r / 720.0 : -1.0 / expm1(-r) - 1.0 / r;
  return u0 + (u1 - u0) * phi;
}

/* Drive the oil temperature of the interval ending at sample k with T_in
 * (dl_simulate): set the input T_ambient of the block to the interval's lag
 * target and keep the solver's cached rates in step.  The temperature row is
 * the only one T_ambient enters when T is a state, linearly (gain 1/T_lag or
 * hA/C), so the cached rates are shifted; without a state every row depends
 * on it and the cache is dropped. */
static void drive_temperature(dl_params *Pl, dl_solver *S, double T_new) {
  double T_old = Pl->s[DL_T_ambient], gain;
  int N = Pl->n_nodes;
  if (T_new == T_old) return;
  Pl->s[DL_T_ambient] = T_new;
  if (Pl->T_mode == 3) {
    dl_solver_invalidate(S);
    return;
  }
  gain = (Pl->T_mode == 2) ? 1.0 / Pl->s[DL_T_lag_s] : Pl->s[DL_hA_thermal] / Pl->s[DL_C_thermal];
  S->Fc[N + 1] += gain * (T_new - T_old);
  S->f[N + 1] += gain * (T_new - T_old);
  /* BDF keeps the temperature's derivatives in its Nordsieck history
   * z_j = h^j T^(j) / j!.  A step of the forcing by dT changes the lag
   * dT/dt = g (T_f - T) as T^(j) += g dT (-g)^(j-1), so each z_j is shifted
   * by that amount: the history stays the exact one of the new forcing. */
  if (S->bq > 0) {
    double c = gain * (T_new - T_old), hj = 1.0, fact = 1.0;
    int j;
    for (j = 1; j <= S->bq; ++j) {
      hj *= S->bh;
      fact *= (double)j;
      S->bz[j][N + 1] += hj * c / fact;
      c *= -gain;
    }
  }
}

int dl_simulate(const dl_params *P, int n, const double *t, const double *x, const double *v,
                const double *a, const double *T_in, double rtol, double atol_p, dl_outputs *out) {
  dl_solver S;
  dl_params Pl; /* a copy whose T_ambient follows T_in (with T_in only) */
  const dl_params *Pu = P;
  double tau = 0.0;
  int k, rc;
  if (!P || !t || !x || !v || !out || n < 1) return DL_ERR_ARG;
  out->failed_index = -1;
  for (k = 1; k < n; ++k)
    if (!(t[k] > t[k - 1])) {
      out->failed_index = k;
      return DL_ERR_INPUT;
    }
  if (T_in) {
    if (!P->finalized || P->T_mode == 0) return DL_ERR_ARG; /* nothing would read it */
    for (k = 0; k < n; ++k)
      if (!dl_T_ok(T_in[k])) {
        out->failed_index = k;
        return DL_ERR_INPUT;
      }
    Pl = *P;
    Pu = &Pl;
    tau = (P->T_mode == 2)                              ? P->s[DL_T_lag_s]
          : (P->T_mode == 1 && P->s[DL_hA_thermal] > 0) ? P->s[DL_C_thermal] / P->s[DL_hA_thermal]
                                                        : 0.0;
    Pl.s[DL_T_ambient] = T_in[0];
  }
  rc = dl_solver_init(&S, Pu, t[0], x[0], v[0], rtol, atol_p);
  if (rc) {
    out->failed_index = 0;
    return rc;
  }
  /* with a measured temperature the run starts at rest at its first sample:
   * dl_solver_init's equilibrium is taken at T_ambient = T_in[0] (the fill's
   * oil mass, expanded to that temperature; a lag's state starts there too) */
  S.light = dl_outputs_light(out);          /* the step ends form only what out keeps */
  S.nopower = !out->E_diss && !out->P_diss; /* nor the dissipated power, if it is not kept */
  for (k = 0; k < n; ++k) {
    if (k > 0 && T_in) drive_temperature(&Pl, &S, lag_target(T_in[k - 1], T_in[k], t[k] - t[k - 1], tau));
    if (k > 0) {
      double dt = t[k] - t[k - 1];
      double x0 = x[k - 1], x1 = x[k], v0 = v[k - 1], v1 = v[k];
      /* cubic Hermite through (x, v) at both ends; v(t) is its derivative */
      double xc[4], vc[4];
      xc[0] = x0;
      xc[1] = v0;
      xc[2] = (3.0 * (x1 - x0) / dt - 2.0 * v0 - v1) / dt;
      xc[3] = (2.0 * (x0 - x1) / dt + v0 + v1) / (dt * dt);
      vc[0] = xc[1];
      vc[1] = 2.0 * xc[2];
      vc[2] = 3.0 * xc[3];
      vc[3] = 0.0;
      rc = dl_solver_advance(&S, t[k], xc, vc, a ? a[k] : 0.0);
      if (rc) {
        out->failed_index = k;
        break;
      }
    } else if (a) {
      /* first sample: include the inertia term of the given acceleration */
      dl_point o0;
      double fd[DL_MAX_STATES];
      dl_model_eval(Pu, x[0], v[0], a[0], S.y, fd, &o0, NULL, NULL, NULL, NULL);
      S.last = o0;
    }
    dl_outputs_store(P, out, (size_t)k, &S.last, S.E_diss);
  }
  out->p_min = S.p_min;
  out->n_steps = S.n_steps;
  out->n_rejected = S.n_rejected;
  out->n_rhs = S.n_rhs;
  out->n_jac = S.n_jac;
  return rc;
}
