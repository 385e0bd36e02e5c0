/* SPDX-License-Identifier: Apache-2.0 */
/*
 * elements/needle.c: a needle bleed (low-speed adjuster): a fixed area, set at
 * design time from the adjuster clicks, with the regularised orifice law.
 * Flows both ways.
 * Spec (in order): Cd, area_m2 m2, dp_transition_Pa Pa.  No table, no
 * tunables; the spec lives in u.spec.
 *
 * Compiled as part of elements.c, which includes it after internal.h.
 */

#define NEEDLE_CD 0
#define NEEDLE_AREA 1
#define NEEDLE_DPT 2

/* Q = Cd A sqrt(2/rho) dp / (dp^2 + dp_t^2)^(1/4)  (dl_orifice_reg), so
 *   mdot = rb Q = Cd A sqrt(2 rb) g(dp),
 *   d/d(dp) = Cd A sqrt(2 rb) g'(dp),  d/d(rb) = mdot / (2 rb).
 * Laminar slope Cd A sqrt(2/rho)/sqrt(dp_t) at dp = 0, the orifice law for
 * |dp| >> dp_t.  dp_t is stated at T_oil and scales with rho nu^2 when the oil
 * temperature moves (o->dp_scale, as the valve's blend pressure does).
 * The lift output stays 0. */
static double needle_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp,
                          double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                          double *lift, double *F_gap) {
  const double *s = e->u.spec;
  double c = s[NEEDLE_CD] * s[NEEDLE_AREA] * sqrt(2.0 * rb), dg;
  double g = dl_orifice_reg(dp, s[NEEDLE_DPT] * o->dp_scale, dm_ddp ? &dg : NULL);
  double mdot = c * g;
  (void)P;
  (void)v;
  (void)dm_dv;
  (void)lift;
  (void)F_gap;
  if (dm_ddp) {
    *dm_ddp = c * dg;
    *dm_drho = 0.5 * mdot / rb;
  }
  return mdot;
}

static const char *const needle_names[] = {"Cd", "area_m2", "dp_transition_Pa"};
static const char *const needle_units[] = {"1", "m2", "Pa"};

/* Finalize: Cd positive, area non-negative (0: a closed needle), dp_t positive. */
static int needle_check(const dl_params *P, dl_elem *e, int k, char *buf, size_t len) {
  const double *s = e->u.spec;
  (void)P;
  if (!(s[NEEDLE_CD] > 0 && isfinite(s[NEEDLE_CD]) && s[NEEDLE_AREA] >= 0 && isfinite(s[NEEDLE_AREA]) &&
        s[NEEDLE_DPT] > 0 && isfinite(s[NEEDLE_DPT]))) {
    snprintf(buf, len, "needle %d: Cd = %g and dp_transition_Pa = %g must be positive, area_m2 = %g non-negative",
             k, s[NEEDLE_CD], s[NEEDLE_DPT], s[NEEDLE_AREA]);
    return 1;
  }
  return 0;
}

static const dl_kind kind_needle = {
    "needle", 3, needle_names, needle_units, 0, dl_kind_plain_spec, NULL, needle_check, needle_flow,
    0, NULL, NULL, 0};
