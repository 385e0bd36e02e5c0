/* SPDX-License-Identifier: Apache-2.0 */
/*
 * test_core.c: the C core on its own, with deterministic output diffed
 * against core/tests/test_core.out (compared to 6 significant digits by
 * tests/test_core_c.py).
 *
 * A change detector, not a proof of correctness: the answer file records what
 * the core computed when it was committed, so any change of numbers shows up
 * here.  A refactoring must leave it unchanged; a deliberate change of the
 * physics or the integrators regenerates it in the same commit and says why.
 * The expected values of the physics are checked against closed forms and
 * invariants in the Python tests (and the two printed checks below).
 *
 * Problem: a twin-tube network (rebound R, compression C, gas reservoir O;
 * four valves with lift tables and a leakage gap) driven by an 8 mm, 30 Hz
 * sine.  It is stiff: the chamber pressure dynamics beta/V dQ/dp reach
 * 1e5-1e6 1/s while the excitation is 190 rad/s.
 * Checks printed: the force at rest equals -(p_gas - p_atm) A_rod, the oil
 * mass is constant, the text serialization round-trips bit for bit.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "damperlab/damperlab.h"
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static void build(dl_params *P) {
  const double Ap = M_PI / 4 * 0.030 * 0.030, Ar = M_PI / 4 * 0.0125 * 0.0125, Aa = Ap - Ar;
  const double Vres = 1.66e-4;
  double dp1[] = {0, 5e5, 20e5, 60e5}, y1[] = {0, 0.0, 0.1e-3, 0.4e-3};
  double dp2[] = {0, 1e5, 10e5}, y2[] = {0, 0, 0.3e-3};
  double dp3[] = {0, 3e5, 30e5}, y3[] = {0, 0, 0.2e-3};
  double dp4[] = {0, 0.2e5, 1e5}, y4[] = {0, 0, 0.8e-3};
  dl_params_init(P);
  dl_params_set(P, DL_x_min, -0.09);
  dl_params_set(P, DL_x_max, 0.09);
  dl_params_add_node(P, Aa * 0.1 + 2e-6, -Aa, 1e-10, 0, 0, 0);
  dl_params_add_node(P, Ap * 0.1 + 3e-6, Ap, 1e-10, 0, 0, 0);
  dl_params_add_node(P, Vres, 0.0, 0.0, 1, 0.45 * Vres, 8e5);
  dl_params_add_valve(P, 0, 1, 0.7, 0.8e-6, 0.020, 30e-6, 1.0, 1.0, 0.5e-3, 0.8e-3, 4, dp1, y1);
  dl_params_add_valve(P, 1, 0, 0.7, 0.0, 0.020, 40e-6, 1.0, 1.0, 0.3e-3, 0.8e-3, 3, dp2, y2);
  dl_params_add_valve(P, 1, 2, 0.7, 0.3e-6, 0.014, 20e-6, 1.0, 1.0, 0.3e-3, 0.5e-3, 3, dp3, y3);
  dl_params_add_valve(P, 2, 1, 0.7, 0.0, 0.016, 40e-6, 1.0, 1.0, 1.0e-3, 1e-3, 3, dp4, y4);
  dl_params_add_gap(P, 0, 1, 0.030, 20e-6, 0.008, -1.0);
}

int main(void) {
  static dl_params P, Q;
  static char text[65536];
  enum { N = 401 };
  static double t[N], x[N], v[N], F[N], F2[N], m[N];
  dl_outputs out, out2;
  char msg[256];
  int k, rc;
  const double A = 8e-3, f = 30.0, w = 2 * M_PI * f, Ar = M_PI / 4 * 0.0125 * 0.0125;

  build(&P);
  rc = dl_params_finalize(&P, msg, sizeof msg);
  printf("finalize %d %s\n", rc, msg);
  {
    double y[DL_MAX_STATES], yd[DL_MAX_STATES];
    dl_point o;
    dl_model_equilibrium(&P, 0.0, y);
    dl_model_rhs(&P, 0.0, 0.0, 0.0, y, yd, &o);
    printf("rest force %.6e N, -(p_gas - p_atm) A_rod %.6e N\n", o.F, -(o.p[2] - 101325.0) * Ar);
  }
  for (k = 0; k < N; ++k) {
    t[k] = k * (4.0 / f) / (N - 1);
    x[k] = A * sin(w * t[k]);
    v[k] = A * w * cos(w * t[k]);
  }
  memset(&out, 0, sizeof out);
  out.F = F;
  out.oil_mass = m;
  rc = dl_simulate(&P, N, t, x, v, NULL, NULL, 1e-3, 1e3, &out);
  printf("simulate %d\n", rc);
  for (k = 300; k < N; k += 10) printf("t %.6f F %.6e\n", t[k], F[k]);
  {
    double mmin = m[0], mmax = m[0];
    for (k = 1; k < N; ++k) {
      if (m[k] < mmin) mmin = m[k];
      if (m[k] > mmax) mmax = m[k];
    }
    printf("oil mass drift below 1e-12: %s\n", (mmax - mmin) / m[0] < 1e-12 ? "yes" : "no");
  }
  dl_params_to_text(&P, text, sizeof text);
  rc = dl_params_from_text(&Q, text, msg, sizeof msg);
  memset(&out2, 0, sizeof out2);
  out2.F = F2;
  dl_simulate(&Q, N, t, x, v, NULL, NULL, 1e-3, 1e3, &out2);
  printf("text round trip %d identical %s\n", rc, memcmp(F, F2, sizeof F) == 0 ? "yes" : "no");
  /* bad input: NaN displacement is an error, never a NaN force */
  x[5] = NAN;
  rc = dl_simulate(&P, N, t, x, v, NULL, NULL, 1e-3, 1e3, &out);
  printf("NaN input -> %d at sample %d\n", rc, out.failed_index);
  return 0;
}
