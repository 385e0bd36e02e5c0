/* SPDX-License-Identifier: Apache-2.0 */
/*
 * damperlab core: the equations of motion of one hydraulic damper and the
 * stiff integrator that advances them.  C99, no globals, no allocation and no
 * I/O in the step.  The Python extension and the FMUs link this same code.
 *
 * Life cycle (SUNDIALS style):
 *   dl_params_init -> dl_params_set / dl_params_add_node / dl_params_add_element
 *   (or dl_params_add_valve / dl_params_add_gap) -> dl_params_finalize
 *   dl_solver_init -> dl_solver_advance ... -> dl_solver_output
 * or, for a whole input series in one call, dl_simulate.
 *
 * Conventions (docs/theory.md): SI units; x is rod extension from mid-stroke
 * (positive = longer, rebound); F is the force on the moving end, positive in
 * tension; pressures are absolute.
 *
 * Return codes are named; negative means failure.
 */
#ifndef DAMPERLAB_H
#define DAMPERLAB_H

/* A source FMU compiled for static linking (the importer defines an FMI
 * function prefix) also prefixes the core's external names: dl_symbols.h is
 * generated per FMU by damperlab.fmu.export, next to this header. */
#if defined(FMI2_FUNCTION_PREFIX) || defined(FMI3_FUNCTION_PREFIX)
#include "dl_symbols.h"
#endif

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32) && defined(DL_BUILD_SHARED)
#define DL_API __declspec(dllexport)
#else
#define DL_API
#endif

/* The one version source: pyproject.toml reads it (scikit-build-core regex
 * provider) and the Python package reports dl_version(). */
#define DL_VERSION "0.1.0"

/* Capacity of one parameter block.  Fixed sizes keep the block a flat,
 * copyable value (FMU get/set state is a memcpy).  Sized for the shipped
 * templates: a twin-tube or mono-tube needs 3 nodes and 5 elements; a TTX-style
 * head (two needle bleeds, two shim valves, two poppets, two check valves, the
 * leakage gap: 9 elements, and intermediate nodes between series elements) fits
 * 6 nodes and 10 elements.  10 is also the width of the FMU's value-reference
 * ranges per element (fmu/dl_fmu.h).  What the limits cost is in docs/develop.md;
 * dl_max_nodes() etc. give them to the bindings. */
#define DL_MAX_NODES 6
#define DL_MAX_ELEMS 10
#define DL_MAX_TABLE 256
#define DL_MAX_STATES (DL_MAX_NODES + 2)     /* node masses, friction, oil temperature */
#define DL_MAX_ME_STATES (DL_MAX_STATES + 1) /* and the rod position (dl_me_rhs) */
#define DL_BDF_QMAX 4                        /* highest order of the BDF integrator (solver_method 2), at most 5 */
/* The oil temperatures the model accepts (K, open interval): every temperature that
 * reaches the oil's laws (a state, an input, a rest or stated temperature) is checked
 * against it; dl_min_temperature() and dl_max_temperature() give it to the bindings. */
#define DL_T_MIN_K 150.0
#define DL_T_MAX_K 600.0

/* Return codes. */
#define DL_SUCCESS 0
#define DL_ERR_ARG (-1)      /* bad argument (index, NULL, size)            */
#define DL_ERR_PARAM (-2)    /* impossible parameter value                  */
#define DL_ERR_INPUT (-3)    /* NaN/inf input or stroke beyond the stops    */
#define DL_ERR_STEP (-4)     /* step size underflow / too many steps        */
#define DL_ERR_SINGULAR (-5) /* singular iteration matrix                   */
#define DL_ERR_STATE (-6)    /* call out of order                           */
#define DL_ERR_PARSE (-7)    /* bad serialized parameter text               */

/* Scalar parameters: one X-macro list is the single source of their names,
 * units and descriptions (the Python binding and the FMU model description
 * read this list).  DL_SCALAR(NAME, unit, default, description) */
#define DL_SCALAR_LIST(X) \
  X(p_atm, "Pa", 101325.0, "ambient (atmospheric) pressure") \
  X(p_vap, "Pa", 2000.0, "vapour / gas-release pressure floor of the oil") \
  X(rho_ref, "kg/m3", 870.0, "oil density at p_atm and T_ref") \
  X(T_ref, "K", 288.15, "reference temperature of rho_ref and beta_ref") \
  X(thermal_expansion, "1/K", 7.0e-4, "volumetric thermal expansion coefficient of the oil") \
  X(beta_ref, "Pa", 1.5e9, "bulk modulus of gas-free oil at T_ref") \
  X(beta_dT, "Pa/K", -8.0e6, "change of the liquid bulk modulus per kelvin") \
  X(alpha0, "1", 0.001, "entrained gas volume fraction at p_atm") \
  X(nu1, "m2/s", 32e-6, "kinematic viscosity at T1 (Walther / ASTM D341 point 1)") \
  X(T1, "K", 313.15, "temperature of viscosity point 1") \
  X(nu2, "m2/s", 6.0e-6, "kinematic viscosity at T2 (Walther / ASTM D341 point 2)") \
  X(T2, "K", 373.15, "temperature of viscosity point 2") \
  X(T_oil, "K", 293.15, "oil temperature of the run") \
  X(T_gas_fill, "K", 293.15, "temperature at which the gas preload is stated") \
  X(gas_n, "1", 1.0, "polytropic exponent of the reservoir gas") \
  X(F_coulomb, "N", 30.0, "seal Coulomb friction level") \
  X(k_presliding, "N/m", 2.0e5, "seal presliding (elastic) stiffness") \
  X(c_presliding, "N.s/m", 0.0, "seal presliding damping") \
  X(c_viscous, "N.s/m", 0.0, "seal viscous friction coefficient") \
  X(v_eps, "m/s", 1.0e-4, "velocity regularisation of |v| in the friction law") \
  X(m_moving, "kg", 0.0, "moving mass seen by the measured force (rod, piston)") \
  X(x_min, "m", -0.1, "end stop: shortest extension") \
  X(x_max, "m", 0.1, "end stop: longest extension") \
  X(p_cavitation, "Pa", 20000.0, "absolute pressure below which a chamber is flagged cavitating") \
  X(re_transition, "1", 50.0, "Reynolds number of the laminar-turbulent orifice blend") \
  X(C_thermal, "J/K", 0.0, "lumped heat capacity of oil and tubes for self-heating (0: temperature fixed)") \
  X(hA_thermal, "W/K", 5.0, "heat transfer conductance from the damper to ambient") \
  X(T_ambient, "K", 293.15, "ambient temperature of the self-heating model") \
  X(solver_method, "1", 1.0, "integrator: 1 RODAS4 (Hairer-Wanner, order 4), 0 Rosenbrock 2(3) (Shampine), 2 BDF (orders 1-4, Newton)") \
  X(F_coulomb_per_Pa, "N/Pa", 0.0, "growth of the seal Coulomb level with the gauge pressure of friction_node") \
  X(friction_node, "1", -1.0, "index of the node whose pressure loads the rod seal (-1: none)") \
  X(thermal_mode, "1", 0.0, "oil temperature: 0 fixed at T_oil (self-heating when C_thermal > 0), 1 self-heating, 2 measured (follows T_ambient / the bulk call's T_in through the lag T_lag_s)") \
  X(T_lag_s, "s", 0.0, "first-order lag of the measured oil temperature (thermal_mode 2; 0: T follows the input)") \
  X(T_stated, "K", 0.0, "temperature at which the elements' stated laminar-blend pressures hold (needle and poppet dp_transition, check ramp; they scale with rho nu^2 from it); 0: T_oil")

#define DL_SCALAR_ENUM(name, unit, def, desc) DL_##name,
typedef enum { DL_SCALAR_LIST(DL_SCALAR_ENUM) DL_NSCALAR } dl_scalar;
#undef DL_SCALAR_ENUM

/* Element kinds of the hydraulic network: tags 1 .. dl_kind_count() index the
 * kind table (core/src/elements.c); dl_kind_index("valve") looks one up by name. */
#define DL_ELEM_VALVE 1     /* orifice with lift table, bleed, channel, gains   */
#define DL_ELEM_GAP 2       /* annular leakage gap (Poiseuille + Couette)       */
#define DL_ELEM_SPEC_MAX 16 /* most spec values of one kind                */

typedef struct {
  double V0;     /* m3   geometric volume at x = 0                        */
  double dVdx;   /* m2   dV/dx (rod extension)                            */
  double c_wall; /* 1/Pa relative wall compliance dV/V per Pa             */
  int has_gas;   /*      1: node holds a free gas volume (reservoir)      */
  double gas_V0; /* m3   gas volume at x = 0, equilibrium                 */
  double gas_p0; /* Pa   absolute gas pressure at x = 0 at T_gas_fill     */
} dl_node;

/* valve (core/src/elements/valve.c) */
typedef struct {
  double Cd, A_bleed, D_seat, A_channel, K, scale_channel, y_max, d_h;
  int n_table;
  double dp_table[DL_MAX_TABLE]; /* Pa, increasing, starting at 0 */
  double y_table[DL_MAX_TABLE];  /* m                              */
  /* derived at finalize */
  double dp_tr;
  double s_table[DL_MAX_TABLE]; /* m/Pa slope of table segment i -> i+1 */
} dl_valve;

/* leakage gap (core/src/elements/gap.c) */
typedef struct {
  double D, b, l, wall_sign;
} dl_gap;

/* One flow element: its kind tag, its nodes and the kind's own fields.  A kind
 * whose spec is a few scalars needs no struct of its own: it keeps them in
 * u.spec, in the order of its spec names. */
typedef struct {
  int kind, from, to;
  union {
    dl_valve valve;
    dl_gap gap;
    double spec[DL_ELEM_SPEC_MAX];
  } u;
} dl_elem;

/* Oil properties at one temperature (model.c uses them; params.c derives them). */
typedef struct {
  double va, vb, vc; /* specific volume law v(p) = va - vb p + vc/(p - p_vap) */
  double mu;         /* Pa s  dynamic viscosity */
  double dp_scale;   /*       laminar-blend pressure relative to T_stated: (rho nu^2)(T)/(rho nu^2)(T_stated) */
  double gas_scale;  /*       gas p V^n constant relative to T_oil: T/T_oil */
} dl_oil;

typedef struct {
  double s[DL_NSCALAR];
  int n_nodes, n_elems;
  dl_node nodes[DL_MAX_NODES];
  dl_elem elems[DL_MAX_ELEMS];
  /* derived by dl_params_finalize (do not set) */
  int finalized;
  unsigned long serial;          /* bumped by each finalize: solvers drop cached Jacobians */
  double rho0, beta, mu, nu;     /* oil at T_oil */
  double rho_st, nu_st;          /* oil at T_stated (T_oil when it is 0): the blend pressures' reference */
  dl_oil oil;                    /* the same as a property set */
  int n_force;                   /* elements whose kind exerts a force on the rod ... */
  int force_elems[DL_MAX_ELEMS]; /* ... and their indices (a light point's flows) */
  int thermal;                   /* 1: the oil temperature is a state (self-heating, or measured with a lag) */
  int T_mode;                    /* 0 fixed, 1 self-heating, 2 measured with lag, 3 measured without lag */
  int fric_node;                 /* node loading the seal friction, -1: the Coulomb level is constant */
  double gas_C[DL_MAX_NODES];    /* p * V^n constant of each gas node at T_oil */
  double m_ref[DL_MAX_NODES];    /* oil mass of each node at x = 0, equilibrium */
  double m_total;
} dl_params;

/* Everything the model reports at one instant. */
typedef struct {
  double F;                  /* N    force on the moving end, + tension      */
  double p[DL_MAX_NODES];    /* Pa   absolute node pressures                 */
  double lift[DL_MAX_ELEMS]; /* m    valve lift (0 for gaps)                 */
  double flow[DL_MAX_ELEMS]; /* m3/s volume flow from -> to                  */
  double V_gas;              /* m3   total free gas volume                   */
  double z;                  /* m    friction presliding state               */
  double F_friction;         /* N                                            */
  double P_diss;             /* W    dissipated power                        */
  double oil_mass;           /* kg   sum of node oil masses                  */
  double T;                  /* K    oil temperature                         */
  double p_min;              /* Pa   lowest node pressure                    */
  int cavitation;            /*      1 when p_min < p_cavitation             */
} dl_point;

/* Solver: a plain value (no pointers besides the parameter block) so that
 * a host may copy it to save and restore state. */
typedef struct {
  const dl_params *P;
  int n; /* number of states = n_nodes + 1 */
  double t, y[DL_MAX_STATES], f[DL_MAX_STATES];
  double h;              /* next step size */
  double h_acc, err_acc; /* last accepted step and its error (step-size controller) */
  double rtol, atol_p, h_max;
  double x, v, a; /* inputs at t */
  double E_diss;  /* J   dissipated energy since init (trapezoid per step) */
  double P_last;  /* W   dissipated power at t */
  double p_min;
  int cavitated;
  dl_point last; /* outputs at t */
  /* model and Jacobian at (t, y, cx, cv), reused by the next step */
  int cvalid;
  unsigned long cserial;
  double cx, cv;
  double Fc[DL_MAX_STATES], Jc[DL_MAX_STATES * DL_MAX_STATES], fxc[DL_MAX_STATES],
      fvc[DL_MAX_STATES], dpdmc[DL_MAX_NODES];
  /* co-simulation history (dl_solver_cosim_step) */
  int have_step, have_dv_prev;
  double dv_prev, v_prev, h_prev; /* last given dv/dt and v, and the last step */
  double xd_end, vd_end;          /* input rates at the end of the last step */
  long n_steps, n_rejected, n_rhs, n_jac;
  int initialized;
  /* BDF (solver_method 2, solver.c): Nordsieck history and Newton state */
  int bq;                                    /* order 1..DL_BDF_QMAX; 0: history not started */
  int bqwait;                                /* accepted steps before h or q may change again */
  int bjvalid, bnj, bnb;                     /* bJ held, steps since it was evaluated, coupled block size */
  unsigned bjopen;                           /* which elements were open (lift > 0) where bJ was evaluated */
  int bep_ok;                                /* bep holds the last step's correction at order bq */
  double bz[DL_BDF_QMAX + 1][DL_MAX_STATES]; /* z_j = h^j y^(j)(t) / j!, j = 0..bq, h = bh */
  double bh;                                 /* step size the history is scaled to */
  double btau[DL_BDF_QMAX];                  /* last accepted step sizes, newest first */
  double bep[DL_MAX_STATES];                 /* last correction y_n - y_n(0), scaled to bh */
  double bJ[DL_MAX_STATES * DL_MAX_STATES], bM[DL_MAX_STATES * DL_MAX_STATES], bwd[DL_MAX_STATES];
  int bpiv[DL_MAX_STATES];
  double bgm;                 /* gamma at which bM = I - gamma bJ was factored */
  double bcrate;              /* Newton convergence rate estimate */
  double bdpdm[DL_MAX_NODES]; /* dp/dm at (t, y): the error weights of the mass states */
  long n_newton, n_lu;        /* BDF: Newton iterations, factorizations of the iteration matrix */
  /* Light step ends (BDF): with light = 1 a step that lands on t1 forms only the
   * outputs the force needs (dl_model_point): last.lift, last.flow and
   * last.P_diss are NaN and f holds the last Newton iterate's rates; last_light
   * says that last is such a point.  dl_solver_output completes it. */
  int light, last_light;
  /* No dissipated power (BDF): with nopower = 1 the model evaluations skip the
   * pressure potentials (a log per node), so P_last, E_diss and last.P_diss are
   * NaN.  dl_simulate sets it for a run whose outputs keep neither E_diss nor
   * P_diss; the self-heating model forms its power whatever it says. */
  int nopower;
} dl_solver;

/* Outputs of a bulk run: caller-owned arrays of n samples (any may be NULL). */
typedef struct {
  double *F, *p, *lift, *flow; /* p: n x n_nodes, lift/flow: n x n_elems (row-major) */
  double *V_gas, *z, *F_friction, *P_diss, *E_diss, *oil_mass, *T;
  int *cavitation;
  double p_min;
  long n_steps, n_rejected, n_rhs, n_jac;
  int failed_index; /* sample index where a failure occurred, else -1 */
} dl_outputs;

/* ---- parameter block ---- */
DL_API const char *dl_version(void);
/* Name and meaning of a return code ("DL_ERR_STEP (step size underflow)");
 * "unknown" for a code that is none of the above. */
DL_API const char *dl_error_name(int rc);
DL_API int dl_params_init(dl_params *P);
DL_API int dl_scalar_count(void);
DL_API const char *dl_scalar_name(int i);
DL_API const char *dl_scalar_unit(int i);
DL_API const char *dl_scalar_description(int i);
DL_API double dl_scalar_default(int i);
DL_API int dl_scalar_index(const char *name);
DL_API int dl_params_set(dl_params *P, int i, double value);
DL_API double dl_params_get(const dl_params *P, int i);
DL_API int dl_params_add_node(dl_params *P, double V0, double dVdx, double c_wall,
                              int has_gas, double gas_V0, double gas_p0);
/* A flow element of kind `kind` (a tag, see dl_kind_index) from node `from` to
 * node `to`: spec holds dl_kind_param_count(kind) values in the order of
 * dl_kind_param_name, and a kind with a table (dl_kind_has_table) takes n_table
 * rows dp[i] -> y[i].  Returns the element index or a negative code. */
DL_API int dl_params_add_element(dl_params *P, int from, int to, int kind, const double *spec,
                                 int n_table, const double *dp, const double *y);
/* The element kinds: tags 1 .. dl_kind_count(), their names, spec value names
 * and units, and whether they take a table. */
DL_API int dl_kind_count(void);
DL_API const char *dl_kind_name(int kind);
DL_API int dl_kind_index(const char *name);
DL_API int dl_kind_param_count(int kind);
DL_API const char *dl_kind_param_name(int kind, int i);
DL_API const char *dl_kind_param_unit(int kind, int i);
DL_API int dl_kind_has_table(int kind);
/* Kind tag of element k, and its spec values (returns their count). */
DL_API int dl_element_kind(const dl_params *P, int k);
DL_API int dl_element_get_spec(const dl_params *P, int k, double *spec);
/* The two shipped kinds with their spec as arguments (dl_params_add_element). */
DL_API int dl_params_add_valve(dl_params *P, int from, int to, double Cd, double A_bleed,
                               double D_seat, double A_channel, double K,
                               double scale_channel, double y_max, double d_h,
                               int n_table, const double *dp, const double *y);
DL_API int dl_params_add_gap(dl_params *P, int from, int to, double D, double b,
                             double l, double wall_sign);
DL_API int dl_params_finalize(dl_params *P, char *msg, size_t msg_len);
/* ---- what a host reads of a parameter block ---- */
DL_API int dl_params_node_count(const dl_params *P);
DL_API int dl_params_elem_count(const dl_params *P);
DL_API int dl_params_is_finalized(const dl_params *P);
/* 1: the oil temperature is a state (self-heating, C_thermal > 0, or measured
 * with a lag, thermal_mode 2 and T_lag_s > 0; finalized block) */
DL_API int dl_params_is_thermal(const dl_params *P);
/* bulk modulus (Pa) of the gas-free oil at T_oil (finalized block) */
DL_API double dl_params_oil_beta(const dl_params *P);
/* Set the ambient temperature (K) of a block without un-finalizing it: the
 * model reads it at each evaluation and finalize derives nothing from it. */
DL_API int dl_params_set_ambient(dl_params *P, double T_ambient);
/* The capacity limits above, for bindings that mirror dl_point. */
DL_API int dl_max_nodes(void);
DL_API int dl_max_elems(void);
DL_API int dl_max_table(void);
DL_API int dl_max_states(void);
DL_API double dl_min_temperature(void);
DL_API double dl_max_temperature(void);
DL_API size_t dl_params_sizeof(void);
DL_API size_t dl_solver_sizeof(void);
DL_API size_t dl_point_sizeof(void);
DL_API size_t dl_outputs_sizeof(void);
/* Text serialization (used to embed a parameter block in an FMU). */
DL_API int dl_params_to_text(const dl_params *P, char *buf, size_t len);
DL_API int dl_params_from_text(dl_params *P, const char *text, char *msg, size_t msg_len);

/* ---- model (for model exchange and independent integrators) ---- */
DL_API int dl_state_count(const dl_params *P);
DL_API int dl_model_rhs(const dl_params *P, double x, double v, double a,
                        const double *y, double *ydot, dl_point *out);
DL_API int dl_model_jacobian(const dl_params *P, double x, double v, double a,
                             const double *y, double *J /* n x n row-major */);
DL_API int dl_model_equilibrium(const dl_params *P, double x0, double *y);
/* Model Exchange for hosts that hold the inputs between their own points
 * (docs/theory.md, Model Exchange with held inputs).  The input is the host's
 * last sample x, v, a, taken age s ago, and the v of the sample before it,
 * span s earlier (span 0: none).  Between samples v continues on the line
 * through the two, for at most DL_ME_SLOPE_SPANS spans (then it is held, so
 * a noisy slope cannot run away), and x moves at that v:
 *   v_e = v + s_v tc,   x_e = x + v t + s_v tc (t - tc / 2),
 *   t = max(age, 0),  tc = min(t, DL_ME_SLOPE_SPANS span),  s_v = (v - v_prev) / span.
 * The rod position x_r is the last state, y = [core states, x_r]:
 *   dx_r/dt = v_e + (x_e - x_r) / tau_x      (tau_x > 0, s)
 * and the network is evaluated at (x_r, v_e, a), so the chamber volumes are
 * continuous whatever the host does.  J (n x n row-major, n =
 * dl_me_state_count), fx = df/dx and fv = df/dv (the sample's x and v) are
 * filled when not NULL. */
#define DL_ME_SLOPE_SPANS 64.0
typedef struct {
  double x, v, a;      /* m, m/s, m/s2: the host's last sample */
  double age;          /* s: time since that sample */
  double v_prev, span; /* m/s, s: the sample of v before it and how long before (0: none) */
} dl_me_input;
DL_API int dl_me_state_count(const dl_params *P);
DL_API int dl_me_rhs(const dl_params *P, const dl_me_input *u, double tau_x, const double *y,
                     double *ydot, dl_point *out, double *J, double *fx, double *fv);
/* Oil mass (kg) node i holds at pressure p (Pa) and extension x (m). */
DL_API double dl_node_mass(const dl_params *P, int i, double p, double x);
/* Gas-free oil density (kg/m3), bulk modulus (Pa) and kinematic viscosity (m2/s)
 * at temperature T (K) by the core's oil laws (finalized block; DL_ERR_ARG
 * outside (dl_min_temperature, dl_max_temperature), the range of every input T). */
DL_API int dl_oil_properties(const dl_params *P, double T, double *rho0, double *beta, double *nu);
/* Volume flow (m3/s) through element k at the given pressures and velocity. */
DL_API int dl_element_flow(const dl_params *P, int k, double p_from, double p_to, double v,
                           double *Q, double *lift);

/* ---- integrator ---- */
DL_API int dl_solver_init(dl_solver *S, const dl_params *P, double t0, double x0,
                          double v0, double rtol, double atol_p);
/* Advance to t1 with inputs x(t) = sum xc[k] (t - S->t)^k, v(t) likewise. */
DL_API int dl_solver_advance(dl_solver *S, double t1, const double xc[4],
                             const double vc[4], double a);
DL_API int dl_solver_output(const dl_solver *S, dl_point *out);
/* Work since init, the first n of: accepted steps, rejected steps, model
 * evaluations, of them with Jacobian, Newton iterations (BDF), factorizations
 * of BDF's iteration matrix.  Returns how many were written. */
#define DL_SOLVER_NSTATS 6
DL_API int dl_solver_stats(const dl_solver *S, long *counts, int n);
/* Drop the cached model evaluation and Jacobians (after the parameter block or
 * the state changed under the solver, e.g. an FMU parameter set). */
DL_API int dl_solver_invalidate(dl_solver *S);
/* Number of states of the solver's problem. */
DL_API int dl_solver_state_count(const dl_solver *S);
/* What a host (the FMU layer) reads and sets of a solver: the time, the next
 * step size, the states y and their rates f at that time (DL_MAX_STATES
 * values each), the tolerances, and the co-simulation history: the solver's x
 * and v at its time and the input rates at the end of the last step (returns 1
 * after the first dl_solver_cosim_step, else 0).  dl_solver_bind points a
 * copied solver (a restored FMU state) at its parameter block (NULL: none). */
DL_API double dl_solver_time(const dl_solver *S);
DL_API double dl_solver_step_size(const dl_solver *S);
DL_API const double *dl_solver_state(const dl_solver *S);
DL_API const double *dl_solver_rates(const dl_solver *S);
DL_API int dl_solver_set_state(dl_solver *S, const double *y, int n);
DL_API int dl_solver_set_tolerances(dl_solver *S, double rtol, double atol_p);
DL_API int dl_solver_inputs(const dl_solver *S, double *x, double *v, double *xd_end, double *vd_end);
DL_API int dl_solver_bind(dl_solver *S, const dl_params *P);

/* One co-simulation step from a host's sampled inputs: x, v (and a) at the
 * step start, and the Taylor coefficients of their time series that the host
 * gave (dx[k], dv[k] for tau^(k+1), k = 0..2, valid where bit k of the mask is
 * set; NULL for none).  Missing coefficients of x are completed from v's
 * (x moves at v), when only dv/dt is given the higher terms of v come from
 * the cubic through the last two given (v, dv/dt) pairs, and the mismatch
 * between the host's x and the solver's own x (and v, when dv/dt is given) is
 * spread over the step as a rate, so chamber volumes never jump.  The FMUs and
 * the Python Solver (rigs) step through this one function.
 * DL_COSIM_V_EXACT in dv_mask: the given v is the input's value at the step
 * start, not an extrapolation to be joined smoothly; v is not spread (it may
 * jump there) and x still is (FMI 3 intermediate update: the host's samples). */
#define DL_COSIM_V_EXACT 8
DL_API int dl_solver_cosim_step(dl_solver *S, double t1, double x, double v, double a,
                                const double *dx, int dx_mask, const double *dv, int dv_mask);
/* m co-simulation steps in one call (a batched host: a road or a recorded
 * input stepped at its own sample times): step k is dl_solver_cosim_step to
 * t1[k] from x[k], v[k], a[k] (a NULL: 0) and the coefficients dx + 3k,
 * dv + 3k (NULL: none; dx_mask, dv_mask as there, one mask for every step).
 * Row k of each non-NULL array of out is the output at t1[k] (as in
 * dl_simulate: NULL means "not wanted"); out's counts are the solver's work
 * since its init.  Stops at the first failing step and sets
 * out->failed_index to it (else -1). */
DL_API int dl_solver_cosim_steps(dl_solver *S, int m, const double *t1, const double *x,
                                 const double *v, const double *a, const double *dx, int dx_mask,
                                 const double *dv, int dv_mask, dl_outputs *out);

/* ---- bulk run: n samples, cubic Hermite input between samples ---- */
/* T_in (K, n samples, NULL: none) drives the oil temperature, linear between
 * samples: the measured oil temperature (thermal_mode 2) or the ambient of the
 * self-heating model; DL_ERR_ARG with the temperature fixed. */
DL_API int dl_simulate(const dl_params *P, int n, const double *t, const double *x,
                       const double *v, const double *a, const double *T_in, double rtol,
                       double atol_p, dl_outputs *out);


/* ---- FMU accessors ---- (core/src/access.c) */
/* Named get/set: DL_SCALAR_LIST names, K<k>, ScaleAch<k> (k-th valve, 1-based),
 * leakageGap (first gap), s_rel and gas_preload (gauge Pa; first gas node).
 * A set un-finalizes the block; call dl_params_finalize before the next step. */
DL_API int dl_access_get(const dl_params *P, const char *name, double *value);
DL_API int dl_access_set(dl_params *P, const char *name, double value);
DL_API int dl_access_exists(const dl_params *P, const char *name);
/* rhs with analytic df/dy (n x n row-major) and input sensitivities df/dx, df/dv. */
DL_API int dl_model_sensitivities(const dl_params *P, double x, double v, double a,
                                  const double *y, double *ydot, dl_point *out, double *J,
                                  double *fx, double *fv);
DL_API double dl_node_reference_mass(const dl_params *P, int i);
/* Consistency of a block or solver read back from outside (a host's saved FMU
 * state): counts, indices, table lengths, orders and pivots in range, every
 * number finite, derived values as finalize gives them (core/src/validate.c).
 * scratch: a caller-owned block for the check's finalized copy.  0 or
 * DL_ERR_PARAM with a one-line reason in msg. */
DL_API int dl_params_validate(const dl_params *P, dl_params *scratch, char *msg, size_t msg_len);
DL_API int dl_solver_validate(const dl_solver *S, const dl_params *P, char *msg, size_t msg_len);
/* A and B have the same network (counts, kinds, node indices, geometry, lift
 * tables); the values FMU parameters change are not compared. */
DL_API int dl_solver_is_initialized(const dl_solver *S);
DL_API int dl_params_same_network(const dl_params *A, const dl_params *B, char *msg, size_t msg_len);
/* ---- end FMU accessors ---- */

#ifdef __cplusplus
}
#endif
#endif
