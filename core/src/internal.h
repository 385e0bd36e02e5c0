/* SPDX-License-Identifier: Apache-2.0 */
/* internal.h: functions and tables shared between the core's translation units. */
#ifndef DAMPERLAB_INTERNAL_H
#define DAMPERLAB_INTERNAL_H
#include "damperlab/damperlab.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- oil (oil.h inline: v(p), potential, node pressures; oil.c: the rest) ---- */
#include "oil.h"
/* T within the model's accepted oil temperatures (DL_T_MIN_K, DL_T_MAX_K) */
static inline int dl_T_ok(double T) { return T > DL_T_MIN_K && T < DL_T_MAX_K; }
void dl_oil_props(const dl_params *P, double T, double *rho0, double *beta, double *nu);
void dl_oil_at(const dl_params *P, double T, dl_oil *o);
double dl_node_mass_of(const dl_params *P, const dl_oil *o, int i, double p, double V, double Vgas);
double dl_node_mass_at(const dl_params *P, const dl_oil *o, int i, double p, double x);

/* ---- element kinds (elements.c, elements/<kind>.c) ----
 * One row of the kind table per kind.  A kind's spec is n_spec named values
 * (spec_names[i] in spec_units[i]) and, when has_table, a lift table of
 * (dp, y) rows; spec_ptr(e, i) is where spec value i is stored.
 *   init   store spec and table in a zeroed element (DL_ERR_ARG if the table is bad)
 *   check  validate at finalize and derive what the flow needs; on failure a
 *          one-line message in buf and a nonzero return
 *   flow   mass flow (kg/s) from dp = p_from - p_to, the mean density rb and
 *          the rod velocity v, with d/d(dp), d/d(rb), d/dv when dm_ddp is not
 *          NULL (the caller zeroes dm_dv, *lift and *F_gap first), the lift
 *          and the shear force on the rod
 *   tunables  names dl_access_get/set understand: "<name><k>" for the k-th
 *          element of the kind (1-based) when numbered, else "<name>" for the
 *          first; each names spec value `spec`. */
typedef struct {
  const char *name;
  int spec;
  int numbered;
} dl_tunable;

typedef double (*dl_flow_fn)(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp,
                             double rb, double v, double *dm_ddp, double *dm_drho, double *dm_dv,
                             double *lift, double *F_gap);

typedef struct {
  const char *name;
  int n_spec;
  const char *const *spec_names;
  const char *const *spec_units;
  int has_table;
  double *(*spec_ptr)(dl_elem *e, int i);
  int (*init)(dl_elem *e, const double *spec, int n_table, const double *dp, const double *y);
  int (*check)(const dl_params *P, dl_elem *e, int k, char *buf, size_t len);
  dl_flow_fn flow;
  int n_tunables;
  const dl_tunable *tunables;
  /* table access for serialization (has_table only) */
  int (*table)(const dl_elem *e, const double **dp, const double **y);
  /* 1: the flow law returns a force on the rod (*F_gap); a light evaluation
   * (dl_model_point) calls only these kinds */
  int exerts_force;
} dl_kind;

/* The kind table: dl_kind_table()[tag - 1] for tags 1 .. dl_kind_count()
 * (functions, not data, so that FMU builds prefix them like every core name);
 * dl_kind_at(tag) is NULL for an unknown tag. */
const dl_kind *const *dl_kind_table(void);
const dl_kind *dl_kind_at(int kind);
/* store spec values in order (the default init of a kind without a table) */
int dl_kind_store_spec(const dl_kind *K, dl_elem *e, const double *spec);
/* spec_ptr of a kind that keeps its spec in u.spec (no struct of its own) */
double *dl_kind_plain_spec(dl_elem *e, int i);

/* Shared laws of the head-valve kinds (needle.c, poppet.c, check.c).
 *
 * Regularised orifice root (C-infinity, odd):
 *   g(dp) = dp / (dp^2 + dpt^2)^(1/4),
 *   g'(dp) = (dp^2/2 + dpt^2) / (dp^2 + dpt^2)^(5/4),
 * so g'(0) = 1/sqrt(dpt) (laminar) and g -> sign(dp) sqrt(|dp|) for |dp| >> dpt
 * (the orifice law).  mdot = Cd A sqrt(2 rb) g(dp) is Q = Cd A sqrt(2/rho) g. */
static inline double dl_orifice_reg(double dp, double dpt, double *dg) {
  double s = dp * dp + dpt * dpt, w = sqrt(sqrt(s));
  if (dg) *dg = (0.5 * dp * dp + dpt * dpt) / (s * w);
  return dp / w;
}

/* C1 piecewise-quadratic ramp from 0 to top, corners smoothed over +-eps
 * (0 < 2 eps <= top):
 *   r = 0                              u <= -eps
 *   r = (u + eps)^2 / (4 eps)          |u| < eps
 *   r = u                              eps <= u <= top - eps
 *   r = top - (top + eps - u)^2/(4 eps)  |u - top| < eps
 *   r = top                            u >= top + eps
 * r' in *dr.  Branches on values only. */
static inline double dl_ramp_c1(double u, double eps, double top, double *dr) {
  if (u <= -eps) {
    *dr = 0.0;
    return 0.0;
  }
  if (u < eps) {
    *dr = (u + eps) / (2.0 * eps);
    return (u + eps) * (u + eps) / (4.0 * eps);
  }
  if (u <= top - eps) {
    *dr = 1.0;
    return u;
  }
  if (u < top + eps) {
    double w = top + eps - u;
    *dr = w / (2.0 * eps);
    return top - w * w / (4.0 * eps);
  }
  *dr = 0.0;
  return top;
}

/* half-width (Pa) of the C1 corner of max(p - p_atm, 0) in the pressure-loaded seal friction (model.c) */
#define DL_FRICTION_P_CORNER 1.0e4

/* A static function the compiler must inline into each caller, so that every
 * caller's constant arguments specialize it (model_eval) */
#if defined(__GNUC__) || defined(__clang__)
#define DL_ALWAYS_INLINE static inline __attribute__((always_inline))
#elif defined(_MSC_VER)
#define DL_ALWAYS_INLINE static __forceinline
#else
#define DL_ALWAYS_INLINE static inline
#endif

/* ---- integrators (lu.c, rosenbrock.c, bdf.c) ---- */
/* Input polynomial p(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 and p'(tau). */
static inline double dl_poly(const double c[4], double tau) { return c[0] + tau * (c[1] + tau * (c[2] + tau * c[3])); }
static inline double dl_dpoly(const double c[4], double tau) { return c[1] + tau * (2.0 * c[2] + 3.0 * tau * c[3]); }
int dl_lu_factor(int n, double *A, int *piv);
void dl_lu_solve(int n, const double *A, const int *piv, double *b);
int dl_coupled_size(int n, int N, const double *J);
int dl_w_factor(int n, int nb, double hg, const double *J, double *W, int *piv, double *wd);
void dl_w_solve(int n, int nb, const double *W, const int *piv, const double *wd, double *b);
/* per-method advances from S->t to t1, called by dl_solver_advance once it has
 * checked the inputs; zscale is the error scale of the friction state */
int dl_ros23_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a, double zscale);
int dl_rodas4_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a, double zscale);
int dl_bdf_advance(dl_solver *S, double t1, const double xc[4], const double vc[4], double a, double zscale);

/* Row k of every non-NULL array of out from the point o and the solver's
 * dissipated energy E_diss (solver.c; the bulk run and the batched cosim) */
void dl_outputs_store(const dl_params *P, dl_outputs *out, size_t k, const dl_point *o, double E_diss);
/* 1 when out keeps no lift, flow or P_diss: its steps may end light (dl_solver.light) */
int dl_outputs_light(const dl_outputs *out);

/* ---- model (model.c) ---- */
int dl_model_eval(const dl_params *P, double x, double v, double a, const double *y,
                  double *ydot, dl_point *out, double *J, double *fx, double *fv,
                  double *dpdm_out);
int dl_model_point(const dl_params *P, double x, double v, double a, const double *y,
                   dl_point *out);
/* dl_model_eval with the dissipated power formed only when power = 1 (else
 * out->P_diss is NaN unless the self-heating model needs it): the BDF's
 * evaluations in a run that keeps neither E_diss nor P_diss (dl_solver.nopower) */
int dl_model_eval_power(const dl_params *P, double x, double v, double a, const double *y,
                        double *ydot, dl_point *out, double *J, double *fx, double *fv,
                        double *dpdm_out, int power);
#endif
