/* SPDX-License-Identifier: Apache-2.0 */
/*
 * dl_fmu.h: the FMI-version-independent part of the damperlab FMUs.
 *
 * One instance = one damper: its own parameter block, solver and inputs; no
 * globals.  fmi2_damper.c and fmi3_damper.c translate the FMI calls into these
 * functions.  It knows the core API only (damperlab.h), not the damper type.
 *
 * Value references (mirrored in src/damperlab/fmu.py, VR_* constants):
 *   1 x, 2 v, 3 a, 4 T_ambient       inputs (m, m/s, m/s2, K)
 *   10 F                             force (N, + tension)
 *   11+i  p of node i (Pa)           20+k lift of element k (m)
 *   30 V_gas  31 P_diss  32 F_friction  33 z  34 p_min   40+k flow of element k
 *   50 cavitation (Boolean)
 *   100+i scalar i of DL_SCALAR_LIST (not T_ambient: it is the input 4)
 *   200+k K(k+1)   210+k ScaleAch(k+1)   220 leakageGap  221 s_rel  222 gas_preload
 *   230 rtol  231 atol_p (Pa)        solver tolerances (co-simulation)
 *   232 tau_x (s)                    relaxation time of the rod-position state (ME)
 *   300+i ME state i: node oil masses minus the mass each holds at its
 *         reference pressure at x_rod, m_i - mref_i - cref_i x_rod (kg), z (m),
 *         T_state (K, self-heating only), last: the rod position x_rod (m)
 *   310+i its derivative
 */
#ifndef DL_FMU_H
#define DL_FMU_H
#include <stddef.h>
#include "damperlab/damperlab.h"

#define DLF_OK 0
#define DLF_WARNING 1
#define DLF_DISCARD 2
#define DLF_ERROR 3
#define DLF_FATAL 4

#define DLF_ME 0
#define DLF_CS 1

enum { DLF_INSTANTIATED = 1,
       DLF_INIT,
       DLF_STEP,
       DLF_EVENT,
       DLF_CONT,
       DLF_TERMINATED };

#define VR_X 1
#define VR_V 2
#define VR_A 3
#define VR_TAMB 4
#define VR_F 10
#define VR_P0 11
#define VR_LIFT0 20
#define VR_VGAS 30
#define VR_PDISS 31
#define VR_FFRIC 32
#define VR_Z 33
#define VR_PMIN 34
#define VR_TOIL 35
#define VR_FLOW0 40
#define VR_CAV 50
#define VR_SCALAR0 100
#define VR_K0 200
#define VR_SCALE0 210
#define VR_GAP 220
#define VR_SREL 221
#define VR_PRELOAD 222
#define VR_RTOL 230
#define VR_ATOL 231
#define VR_TAUX 232
#define VR_STATE0 300
#define VR_DER0 310
/* the per-node, per-element and per-state ranges above are 10 wide at most */
#if DL_MAX_NODES > 9 || DL_MAX_ELEMS > 10 || DL_MAX_ME_STATES > 10
#error "the core's limits exceed the FMU value-reference ranges (dl_fmu.h)"
#endif

/* Accepted range of the T_ambient input (K): -100 degC .. 200 degC.  Wider than
 * any vehicle ambient, narrow enough to reject a value given in degC (20) or a
 * garbage number before it drives the oil temperature and viscosity law. */
#define DLF_TAMB_MIN 173.15
#define DLF_TAMB_MAX 473.15

typedef void (*dlf_log_fn)(void *ctx, const char *instance, int status, const char *category,
                           const char *msg);

/* Everything that get/set FMU state copies: plain values only. */
typedef struct {
  dl_params P;         /* working block (parameters as set by the host) */
  dl_solver S;         /* co-simulation integrator (S.P -> P of this copy's owner) */
  double x, v, a;      /* inputs as set */
  double dx[3], dv[3]; /* input Taylor coefficients (orders 1..3) for the next step */
  int dx_set[3], dv_set[3];
  double dT[3]; /* T_ambient Taylor coefficients (FMI 2 CS) for the next step */
  int dT_set;
  double y[DL_MAX_ME_STATES]; /* model-exchange states (absolute core states, then x_rod) */
  double mref[DL_MAX_STATES]; /* reference node masses of the run (ME state offset) */
  double cref[DL_MAX_NODES];  /* dm/dx of each node at its reference pressure (kg/m) */
  double t;                   /* time (ME: set by host; CS: S.t) */
  double t_start;
  double rtol, atol_p;
  double tau_x; /* relaxation time of x_rod toward the input x (ME, s) */
  /* ME: the time of the host's last sample of x, v (set at the time last set
   * with setTime), and the time and v of the sample before (dl_me_input) */
  double me_t, me_tp, me_vp;
  int me_n;              /* samples so far: 0, 1, or 2 (a sample before exists) */
  double xd_end, vd_end; /* input rates at the end of the last step */
  double iu_t, iu_v;     /* FMI 3 intermediate update: the host's last sample of v */
  int iu_have;           /* 1 once the host has set v in an intermediate update */
  int mode, dirty, out_valid;
  dl_point out;                  /* outputs at the current time and inputs */
  double ydot[DL_MAX_ME_STATES]; /* CS: the solver's rates, then v */
} dlf_data;

struct dlf_state;
typedef struct {
  int kind; /* DLF_ME or DLF_CS */
  char name[128];
  dlf_log_fn log;
  void *log_ctx;
  int logging_on;
  void *(*calloc_fn)(size_t, size_t);
  void (*free_fn)(void *);
  dl_params P0; /* the block as loaded from resources (for reset) */
  /* FMI 3 intermediate update (co-simulation): when set, a doStep ends each of
   * the integrator's own steps at an intermediate point and calls iu(iu_ctx, t)
   * there; the host may read the outputs and set the inputs x, v, a and
   * T_ambient at t (dl_fmu.c, dlf_do_step).  Not part of the FMU state. */
  void (*iu)(void *ctx, double t);
  void *iu_ctx;
  int in_iu;                     /* 1 while the host's callback runs */
  int fmi_version;               /* 2 or 3: set by the wrapper, written into serialized states */
  unsigned long long param_hash; /* FNV-1a 64 of the resource parameter text */
  struct dlf_state *states;      /* live FMU states of this instance (linked list) */
  dlf_data d;
} dlf;

/* Decode an FMI 2 resource URI (file:///, file:/, file://localhost/;
 * percent-decoding) into a path with a trailing '/'.  Returns 0 on success. */
int dlf_uri_to_path(const char *uri, char *path, size_t len);

dlf *dlf_new(const char *instance_name, int kind, const char *resource_dir, dlf_log_fn log,
             void *log_ctx, int logging_on, void *(*calloc_fn)(size_t, size_t),
             void (*free_fn)(void *));
void dlf_free(dlf *F);
void dlf_logf(dlf *F, int status, const char *category, const char *fmt, ...);

int dlf_setup(dlf *F, double t_start);
int dlf_enter_init(dlf *F);
int dlf_exit_init(dlf *F);
int dlf_terminate(dlf *F);
int dlf_reset(dlf *F);

int dlf_get_real(dlf *F, const unsigned *vr, size_t n, double *value);
int dlf_set_real(dlf *F, const unsigned *vr, size_t n, const double *value);
int dlf_get_bool(dlf *F, const unsigned *vr, size_t n, int *value);
int dlf_set_input_derivatives(dlf *F, const unsigned *vr, size_t n, const int *order,
                              const double *value);
int dlf_get_output_derivatives(dlf *F, const unsigned *vr, size_t n, const int *order,
                               double *value);
int dlf_do_step(dlf *F, double t, double h);

/* model exchange */
int dlf_n_states(const dlf *F);
int dlf_set_time(dlf *F, double t);
int dlf_set_states(dlf *F, const double *x, size_t n);
int dlf_get_states(dlf *F, double *x, size_t n);
int dlf_get_derivatives(dlf *F, double *dx, size_t n);
int dlf_get_nominals(dlf *F, double *x, size_t n);
int dlf_directional(dlf *F, const unsigned *unknown, size_t nu, const unsigned *known, size_t nk,
                    const double *dknown, double *dunknown);
int dlf_mode_check(dlf *F, const char *fn, int allowed_mask);
/* Every parameter of P that has a range (DL_FMU_RANGES) within it; logs and
 * returns DLF_ERROR naming the first one outside. */
int dlf_check_ranges(dlf *F, const dl_params *P, const char *fn);
#define DLF_M(m) (1 << (m))

/* FMU state.  A state is an opaque dlf_state (dl_fmu.c) on the instance's
 * list of live states: set, serialize and free refuse any pointer that is not
 * on it (freed already, or another instance's).  A serialized state is a
 * header of DLF_HDR_WORDS 32-bit words
 *   magic "DLFS", format version, payload size, instance kind (ME 0 / CS 1),
 *   FMI version, parameter hash (FNV-1a 64 of the resource parameter text:
 *   low word, high word), checksum
 * followed by the payload (the dlf_data bytes).  The checksum is FNV-1a 32 over
 * header words 0..6 and the payload.  Every field of a state read back is
 * validated before use (dlf_state_check). */
#define DLF_HDR_WORDS 8
#define DLF_STATE_FORMAT 4u /* 4: the integrator carries its light-step-end flags */
unsigned dlf_fnv1a32(const unsigned char *p, size_t n, unsigned h);
void *dlf_state_get(dlf *F, void *reuse);
int dlf_state_set(dlf *F, const void *s);
int dlf_state_free(dlf *F, void *s);
int dlf_state_check(dlf *F, const dlf_data *s, const char *fn);
size_t dlf_serialized_size(void);
int dlf_serialize(dlf *F, const void *s, unsigned char *buf, size_t len);
/* Deserialize into *state: reuses *state when it is a live state of F, else a new one. */
int dlf_deserialize_into(dlf *F, const unsigned char *buf, size_t len, void **state);
/* FMI 2 resource URI (file:///, file:/, file://localhost/; percent-decoded) and
 * FMI 3 resource path (used as it is) -> a path with a trailing '/'. */
int dlf_plain_path(const char *in, char *path, size_t len);
#endif
