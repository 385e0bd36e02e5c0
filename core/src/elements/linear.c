/* SPDX-License-Identifier: Apache-2.0 */
/*
 * elements/linear.c: a laminar (linear) resistance, the simplest element kind
 * and the one the tests use to check the kind table end to end:
 *   Q = G (p_from - p_to),  mdot = rb Q.
 * Spec: G m3/(s Pa) (conductance, >= 0).  No table, no tunables; the spec
 * lives in the element's generic u.spec.
 *
 * Compiled as part of elements.c, which includes it after internal.h.
 */

/* mdot = rb G dp;  d/d(dp) = rb G, d/d(rb) = G dp. */
static double linear_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp,
                          double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                          double *lift, double *F_gap) {
  const double G = e->u.spec[0];
  (void)P;
  (void)o;
  (void)v;
  (void)dm_dv;
  (void)lift;
  (void)F_gap;
  if (dm_ddp) {
    *dm_ddp = rb * G;
    *dm_drho = G * dp;
  }
  return rb * G * dp;
}

static const char *const linear_names[] = {"G"};
static const char *const linear_units[] = {"m3/(s.Pa)"};

/* Finalize: a finite, non-negative conductance. */
static int linear_check(const dl_params *P, dl_elem *e, int k, char *buf, size_t len) {
  (void)P;
  if (!(e->u.spec[0] >= 0.0 && isfinite(e->u.spec[0]))) {
    snprintf(buf, len, "linear %d: conductance G must be finite and non-negative", k);
    return 1;
  }
  return 0;
}

static const dl_kind kind_linear = {
    "linear", 1, linear_names, linear_units, 0, dl_kind_plain_spec, NULL, linear_check, linear_flow,
    0, NULL, NULL, 0};
