/* SPDX-License-Identifier: Apache-2.0 */
/*
 * elements/poppet.c: a spring-loaded poppet (high-speed adjuster: the preload
 * is set at design time from the adjuster turns).  One-way, quasi-static lift
 * (an algebraic law of dp, like the shim valves' lift tables: no poppet mass,
 * no chattering).
 * Spec (in order): Cd, seat_diameter_m m, preload_N N, spring_rate_N_per_m N/m,
 * max_lift_m m, ramp_Pa Pa (width of the regularised opening, in pressure),
 * dp_transition_Pa Pa.  Derived at finalize in u.spec after the spec: the seat
 * area A_s and the corner half-width eps (m).  No table, no tunables.
 *
 * Compiled as part of elements.c, which includes it after internal.h.
 */

#define POPPET_CD 0
#define POPPET_D 1
#define POPPET_F0 2
#define POPPET_K 3
#define POPPET_YMAX 4
#define POPPET_RAMP 5
#define POPPET_DPT 6
#define POPPET_AS 7  /* derived: pi d^2 / 4 */
#define POPPET_EPS 8 /* derived: ramp_Pa A_s / k */

/* Seat area A_s = pi d^2/4; spring force balance u = (dp A_s - F_0)/k (m);
 * lift y = r(u) (dl_ramp_c1: 0 .. y_max, corners smoothed over
 * eps = ramp_Pa A_s / k), dy/d(dp) = r'(u) A_s / k;
 *   Q = Cd pi d y sqrt(2/rho) dp / (dp^2 + dp_t^2)^(1/4),
 *   mdot = Cd pi d sqrt(2 rb) y g(dp),
 *   d/d(dp) = Cd pi d sqrt(2 rb) (y' g + y g'),  d/d(rb) = mdot / (2 rb).
 * Shut (y = 0, no flow) for dp <= F_0/A_s - ramp_Pa: with F_0 >= ramp_Pa A_s
 * no flow runs backwards.  dp_t scales with rho nu^2 as the needle's does.
 * The lift y goes to the element's lift output. */
static double poppet_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp,
                          double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                          double *lift, double *F_gap) {
  const double *s = e->u.spec;
  double dr, u = (dp * s[POPPET_AS] - s[POPPET_F0]) / s[POPPET_K];
  double y = dl_ramp_c1(u, s[POPPET_EPS], s[POPPET_YMAX], &dr), c, g, dg, mdot;
  (void)P;
  (void)v;
  (void)dm_dv;
  (void)F_gap;
  *lift = y;
  if (y == 0.0 && dr == 0.0) { /* shut: no flow and every derivative zero */
    if (dm_ddp) {
      *dm_ddp = 0.0;
      *dm_drho = 0.0;
    }
    return 0.0;
  }
  c = s[POPPET_CD] * M_PI * s[POPPET_D] * sqrt(2.0 * rb);
  g = dl_orifice_reg(dp, s[POPPET_DPT] * o->dp_scale, dm_ddp ? &dg : NULL);
  mdot = c * y * g;
  if (dm_ddp) {
    *dm_ddp = c * (dr * s[POPPET_AS] / s[POPPET_K] * g + y * dg);
    *dm_drho = 0.5 * mdot / rb;
  }
  return mdot;
}

static const char *const poppet_names[] = {"Cd", "seat_diameter_m", "preload_N", "spring_rate_N_per_m",
                                           "max_lift_m", "ramp_Pa", "dp_transition_Pa"};
static const char *const poppet_units[] = {"1", "m", "N", "N/m", "m", "Pa", "Pa"};

/* Finalize: Cd, diameter, rate, lift, ramp and dp_t positive, preload
 * non-negative, and the two smoothed corners must not overlap
 * (2 eps <= y_max, eps = ramp_Pa A_s / k); derives A_s and eps. */
static int poppet_check(const dl_params *P, dl_elem *e, int k, char *buf, size_t len) {
  double *s = e->u.spec;
  int i;
  (void)P;
  for (i = 0; i < 7; ++i)
    if (!isfinite(s[i])) {
      snprintf(buf, len, "poppet %d: %s = %g is not finite", k, poppet_names[i], s[i]);
      return 1;
    }
  if (!(s[POPPET_CD] > 0 && s[POPPET_D] > 0 && s[POPPET_K] > 0 && s[POPPET_YMAX] > 0 && s[POPPET_RAMP] > 0 &&
        s[POPPET_DPT] > 0)) {
    snprintf(buf, len, "poppet %d: Cd, seat_diameter_m, spring_rate_N_per_m, max_lift_m, ramp_Pa and "
                       "dp_transition_Pa must be positive",
             k);
    return 1;
  }
  if (!(s[POPPET_F0] >= 0)) {
    snprintf(buf, len, "poppet %d: preload_N = %g must be non-negative", k, s[POPPET_F0]);
    return 1;
  }
  s[POPPET_AS] = 0.25 * M_PI * s[POPPET_D] * s[POPPET_D];
  s[POPPET_EPS] = s[POPPET_RAMP] * s[POPPET_AS] / s[POPPET_K];
  if (!(2.0 * s[POPPET_EPS] <= s[POPPET_YMAX])) {
    snprintf(buf, len, "poppet %d: ramp_Pa = %g spans a lift of %g m, more than max_lift_m/2 = %g m", k,
             s[POPPET_RAMP], s[POPPET_EPS], 0.5 * s[POPPET_YMAX]);
    return 1;
  }
  return 0;
}

static const dl_kind kind_poppet = {
    "poppet", 7, poppet_names, poppet_units, 0, dl_kind_plain_spec, NULL, poppet_check, poppet_flow,
    0, NULL, NULL, 0};
