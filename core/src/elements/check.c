/* SPDX-License-Identifier: Apache-2.0 */
/*
 * elements/check.c: a one-way check valve (the other direction's return
 * path in a TTX-style head): shut below its crack pressure, fully open
 * ramp_Pa above it.
 * Spec (in order): Cd, area_m2 m2 (open port area), crack_pressure_Pa Pa,
 * ramp_Pa Pa.  Derived at finalize in u.spec after the spec: the lift of the
 * equivalent disc at full opening, D/4 with D = sqrt(4 A / pi).  No table, no
 * tunables.
 *
 * Compiled as part of elements.c, which includes it after internal.h.
 */

#define CHECK_CD 0
#define CHECK_AREA 1
#define CHECK_PCRACK 2
#define CHECK_RAMP 3
#define CHECK_YFULL 4 /* derived: sqrt(4 A / pi) / 4 */

/* Opening fraction f(s), s = (dp - p_crack)/ramp_Pa, a C1 ramp from 0 to 1:
 *   f = 0 (s <= 0),  2 s^2 (s < 1/2),  1 - 2 (1 - s)^2 (s < 1),  1 (s >= 1),
 * that is dl_ramp_c1(2 s - 1/2, 1/2, 1), f' = 2 r' / ramp_Pa per Pa;
 *   Q = Cd A f sqrt(2/rho) dp / (dp^2 + dp_t^2)^(1/4),  dp_t = ramp_Pa,
 *   mdot = Cd A sqrt(2 rb) f g(dp),
 *   d/d(dp) = Cd A sqrt(2 rb) (f' g + f g'),  d/d(rb) = mdot / (2 rb).
 * With p_crack >= 0 no flow runs backwards.  dp_t scales with rho nu^2 as the
 * needle's does.  Lift output: f D/4, the lift of a disc of the port's
 * diameter D = sqrt(4 A/pi) whose curtain pi D y equals the port area A at
 * full opening. */
static double check_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp,
                         double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                         double *lift, double *F_gap) {
  const double *s = e->u.spec;
  double dr, f = dl_ramp_c1(2.0 * (dp - s[CHECK_PCRACK]) / s[CHECK_RAMP] - 0.5, 0.5, 1.0, &dr);
  double c, g, dg, mdot;
  (void)P;
  (void)v;
  (void)dm_dv;
  (void)F_gap;
  *lift = f * s[CHECK_YFULL];
  if (f == 0.0 && dr == 0.0) { /* shut */
    if (dm_ddp) {
      *dm_ddp = 0.0;
      *dm_drho = 0.0;
    }
    return 0.0;
  }
  c = s[CHECK_CD] * s[CHECK_AREA] * sqrt(2.0 * rb);
  g = dl_orifice_reg(dp, s[CHECK_RAMP] * o->dp_scale, dm_ddp ? &dg : NULL);
  mdot = c * f * g;
  if (dm_ddp) {
    *dm_ddp = c * (2.0 * dr / s[CHECK_RAMP] * g + f * dg);
    *dm_drho = 0.5 * mdot / rb;
  }
  return mdot;
}

static const char *const check_names[] = {"Cd", "area_m2", "crack_pressure_Pa", "ramp_Pa"};
static const char *const check_units[] = {"1", "m2", "Pa", "Pa"};

/* Finalize: Cd, area and ramp positive, crack pressure non-negative; derives
 * the full-opening lift of the equivalent disc. */
static int check_check(const dl_params *P, dl_elem *e, int k, char *buf, size_t len) {
  double *s = e->u.spec;
  (void)P;
  if (!(s[CHECK_CD] > 0 && isfinite(s[CHECK_CD]) && s[CHECK_AREA] > 0 && isfinite(s[CHECK_AREA]) &&
        s[CHECK_RAMP] > 0 && isfinite(s[CHECK_RAMP]))) {
    snprintf(buf, len, "check %d: Cd = %g, area_m2 = %g and ramp_Pa = %g must be positive", k, s[CHECK_CD],
             s[CHECK_AREA], s[CHECK_RAMP]);
    return 1;
  }
  if (!(s[CHECK_PCRACK] >= 0 && isfinite(s[CHECK_PCRACK]))) {
    snprintf(buf, len, "check %d: crack_pressure_Pa = %g must be non-negative", k, s[CHECK_PCRACK]);
    return 1;
  }
  s[CHECK_YFULL] = 0.25 * sqrt(4.0 * s[CHECK_AREA] / M_PI);
  return 0;
}

static const dl_kind kind_check = {
    "check", 4, check_names, check_units, 0, dl_kind_plain_spec, NULL, check_check, check_flow,
    0, NULL, NULL, 0};
