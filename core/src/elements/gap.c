/* SPDX-License-Identifier: Apache-2.0 */
/*
 * elements/gap.c: the annular leakage gap between piston and tube
 * (Poiseuille flow driven by dp plus Couette flow dragged by the rod).
 * Spec (in order): D m (diameter), b m (radial clearance), l m (length),
 * wall_sign (+1 / -1: which wall moves with the rod relative to from -> to).
 * Tunable: leakageGap (b of the first gap).
 *
 * Compiled as part of elements.c, which includes it after internal.h.
 */

/* Gap flow (thesis eq. 5):  Q = pi D (b^3 dp / (12 mu l) + wall_sign v b / 2),
 * mdot = rb Q, and the shear force on the piston
 *   F_gap = pi D (-wall_sign dp b / 2 + mu l v / b). */
static double gap_flow(const dl_params *P, const dl_oil *o, const dl_elem *el, double dp,
                       double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                       double *lift, double *F_gap) {
  const dl_gap *e = &el->u.gap;
  double cp = M_PI * e->D * e->b * e->b * e->b / (12.0 * o->mu * e->l);
  double cv = M_PI * e->D * e->wall_sign * e->b * 0.5;
  double Q = cp * dp + cv * v, mdot;
  (void)P;
  (void)lift;
  *F_gap = M_PI * e->D * (-e->wall_sign * dp * e->b * 0.5 + o->mu * e->l * v / e->b);
  mdot = rb * Q;
  if (dm_ddp) {
    *dm_ddp = rb * cp;
    *dm_drho = Q;
    *dm_dv = rb * cv;
  }
  return mdot;
}

static double *gap_spec(dl_elem *el, int i) {
  dl_gap *e = &el->u.gap;
  double *p[] = {&e->D, &e->b, &e->l, &e->wall_sign};
  return (i >= 0 && i < 4) ? p[i] : NULL;
}

static const char *const gap_names[] = {"D", "b", "l", "wall_sign"};
static const char *const gap_units[] = {"m", "m", "m", "1"};
static const dl_tunable gap_tunables[] = {{"leakageGap", 1, 0}};

/* Finalize: diameter, clearance and length positive. */
static int gap_check(const dl_params *P, dl_elem *el, int k, char *buf, size_t len) {
  const dl_gap *e = &el->u.gap;
  (void)P;
  if (!(e->D > 0 && e->b > 0 && e->l > 0)) {
    snprintf(buf, len, "gap %d: diameter, gap and length must be positive", k);
    return 1;
  }
  return 0;
}

static const dl_kind kind_gap = {
    "gap", 4, gap_names, gap_units, 0, gap_spec, NULL, gap_check, gap_flow, 1, gap_tunables, NULL, 1};
