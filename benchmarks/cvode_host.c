/* SPDX-License-Identifier: Apache-2.0 */
/*
 * cvode_host.c: a C host that integrates an FMI 2 Model Exchange FMU with
 * SUNDIALS CVODE (BDF, Newton, dense direct linear solver), the peer of the
 * co-simulation doStep timed by fmu/tests/host.c.  benchmarks/bench_fmu.py
 * builds and runs it; it is no test and no part of CI.
 *
 *   cvode_host LIB.so RESOURCE_URI GUID --nx N --vr-states S1,.. --vr-ders D1,..
 *              [--vr-x 1] [--vr-v 2] [--vr-a 3] [--vr-F 10] [--nz 0]
 *              [--amp-mm 8] [--freq-hz 30] [--periods 10] [--dt-out 1e-3]
 *              [--rtol 1e-5] [--atol-factor 1] [--jac fd|dd] [--max-step 1e-3]
 *              [--repeat 7] [--out FILE] [--set VR=VALUE]...
 *
 * Input (exact, no hold): x(t) = A sin(w t), v(t) = A w cos(w t),
 * a(t) = -A w^2 sin(w t), set with fmi2SetReal in every right-hand-side and
 * Jacobian evaluation after fmi2SetTime and before fmi2SetContinuousStates.
 *
 * Tolerances: rtol, and atol_i = atol_factor * rtol * nominal_i with the FMU's
 * fmi2GetNominalsOfContinuousStates (atol_factor 1 is FMPy's CVodeSolver rule),
 * so one number moves both.
 *
 * Jacobian: "fd" is CVODE's internal difference quotient; "dd" builds each
 * column j as fmi2GetDirectionalDerivative(ders; state j, seed 1).
 *
 * Output: CVode in CV_NORMAL mode to each output time k dt_out (CVODE
 * interpolates its Nordsieck history there); the force F is read after setting
 * time, inputs and the returned states.  --out writes "t F" lines of the
 * full-length run.
 *
 * Timing (CLOCK_MONOTONIC, and the thread's CPU time beside it, "cpu_"): each of --repeat rounds runs the full length T and
 * T/2 (interleaved), each run from fmi2Instantiate to fmi2FreeInstance.  The
 * steady cost is (min wall(T) - min wall(T/2)) / (t_end(T) - t_end(T/2)) in
 * host seconds per simulated second; the fixed part min wall(T) - steady *
 * t_end(T).  --repeat 0 runs the full length once, untimed (accuracy only).
 * CVODE's counters of the last full-length run are printed.
 *
 * FMUs with event indicators are refused (--nz > 0): the damper FMU declares
 * none, and this host has no event iteration.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "fmi2Functions.h"

#define MAXN 16
#define MAXSET 32

/* the FMI 2 ME entry points the host calls */
typedef struct {
  fmi2InstantiateTYPE *instantiate;
  fmi2FreeInstanceTYPE *free_instance;
  fmi2SetupExperimentTYPE *setup;
  fmi2EnterInitializationModeTYPE *enter_init;
  fmi2ExitInitializationModeTYPE *exit_init;
  fmi2NewDiscreteStatesTYPE *new_discrete;
  fmi2EnterContinuousTimeModeTYPE *enter_cont;
  fmi2TerminateTYPE *terminate;
  fmi2SetRealTYPE *set_real;
  fmi2GetRealTYPE *get_real;
  fmi2SetTimeTYPE *set_time;
  fmi2SetContinuousStatesTYPE *set_states;
  fmi2GetContinuousStatesTYPE *get_states;
  fmi2GetDerivativesTYPE *get_ders;
  fmi2GetNominalsOfContinuousStatesTYPE *get_nominals;
  fmi2GetDirectionalDerivativeTYPE *dir_der;
} api;

/* the command line */
typedef struct {
  const char *lib, *uri, *guid, *out;
  int nx, nz, repeat, use_dd;
  fmi2ValueReference vr_states[MAXN], vr_ders[MAXN], vr_in[3], vr_F;
  double A, w, periods, dt_out, rtol, atol_factor, max_step;
  int nset;
  fmi2ValueReference set_vr[MAXSET];
  double set_val[MAXSET];
} config;

/* one run's instance, its counters and outputs */
typedef struct {
  const api *f;
  const config *cfg;
  fmi2Component c;
  long n_rhs, n_jac; /* model derivative evaluations in rhs(); Jacobians built in jac() */
  int failed;        /* an FMI call failed inside a callback */
} run_ctx;

/* CVODE's counters of one run */
typedef struct {
  long steps, rhs, rhs_ls, jac, newton, newton_fail, err_fail, lsetups, model_rhs;
  double t_end;
} counters;

static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
  (void)env;
  if (st == fmi2OK || getenv("HOST_QUIET")) return;
  fprintf(stderr, "[%s %d %s] %s\n", inst, (int)st, cat ? cat : "", msg);
}

static double clock_s(clockid_t id) {
  struct timespec ts;
  clock_gettime(id, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Sets time t and the exact sine inputs x = A sin(wt), v = A w cos(wt),
 * a = -A w^2 sin(wt) on the instance. */
static int set_inputs(run_ctx *R, double t) {
  const config *C = R->cfg;
  double s = sin(C->w * t), u[3];
  u[0] = C->A * s;
  u[1] = C->A * C->w * cos(C->w * t);
  u[2] = -C->A * C->w * C->w * s;
  if (R->f->set_time(R->c, t) != fmi2OK) return 1;
  return R->f->set_real(R->c, C->vr_in, 3, u) != fmi2OK;
}

/* CVODE right-hand side: ydot = der(x) of the FMU at (t, inputs(t), y). */
static int rhs(double t, N_Vector y, N_Vector ydot, void *ud) {
  run_ctx *R = (run_ctx *)ud;
  size_t n = (size_t)R->cfg->nx;
  R->n_rhs++;
  if (set_inputs(R, t) || R->f->set_states(R->c, N_VGetArrayPointer(y), n) != fmi2OK ||
      R->f->get_ders(R->c, N_VGetArrayPointer(ydot), n) != fmi2OK) {
    R->failed = 1;
    return 1; /* recoverable: CVODE retries with a smaller step */
  }
  return 0;
}

/* CVODE Jacobian from directional derivatives: column j = d der(x) / d x_j,
 * one fmi2GetDirectionalDerivative per state with seed 1. */
static int jac(double t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1, N_Vector t2, N_Vector t3) {
  run_ctx *R = (run_ctx *)ud;
  const config *C = R->cfg;
  const double one = 1.0;
  int j;
  (void)fy; (void)t1; (void)t2; (void)t3;
  R->n_jac++;
  if (set_inputs(R, t) || R->f->set_states(R->c, N_VGetArrayPointer(y), (size_t)C->nx) != fmi2OK) {
    R->failed = 1;
    return 1;
  }
  for (j = 0; j < C->nx; ++j)
    if (R->f->dir_der(R->c, C->vr_ders, (size_t)C->nx, &C->vr_states[j], 1, &one, SM_COLUMN_D(J, j)) != fmi2OK) {
      R->failed = 1;
      return 1;
    }
  return 0;
}

/* One run from instantiation to free over [0, T]: F at each output time into
 * F[k] (t into tout[k]), k < n_out; returns the number of outputs reached or
 * -1 on a setup failure. */
static int run_once(const api *f, const config *C, double T, double *tout, double *F, counters *K) {
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2EventInfo ev;
  run_ctx R;
  SUNContext ctx = NULL;
  N_Vector y = NULL, atol = NULL;
  SUNMatrix Jm = NULL;
  SUNLinearSolver LS = NULL;
  void *mem = NULL;
  double nom[MAXN], u0[3];
  int n_out = (int)floor(T / C->dt_out + 0.5), k, i, reached = -1;
  memset(&R, 0, sizeof R);
  memset(K, 0, sizeof *K);
  R.f = f;
  R.cfg = C;
  R.c = f->instantiate("cvode", fmi2ModelExchange, C->guid, C->uri, &cb, fmi2False, fmi2False);
  if (!R.c) { fprintf(stderr, "cvode_host: fmi2Instantiate failed\n"); return -1; }
  if (f->setup(R.c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) goto done;
  if (C->nset && f->set_real(R.c, C->set_vr, (size_t)C->nset, C->set_val) != fmi2OK) {
    fprintf(stderr, "cvode_host: --set rejected by the FMU\n");
    goto done;
  }
  if (f->enter_init(R.c) != fmi2OK) goto done;
  u0[0] = 0.0; u0[1] = C->A * C->w; u0[2] = 0.0;
  if (f->set_real(R.c, C->vr_in, 3, u0) != fmi2OK || f->exit_init(R.c) != fmi2OK) goto done;
  memset(&ev, 0, sizeof ev);
  ev.newDiscreteStatesNeeded = fmi2True;
  while (ev.newDiscreteStatesNeeded) if (f->new_discrete(R.c, &ev) != fmi2OK) goto done;
  if (f->enter_cont(R.c) != fmi2OK) goto done;

#if SUNDIALS_VERSION_MAJOR >= 7
  if (SUNContext_Create(SUN_COMM_NULL, &ctx)) goto done;
#else
  if (SUNContext_Create(NULL, &ctx)) goto done;
#endif
  y = N_VNew_Serial(C->nx, ctx);
  atol = N_VNew_Serial(C->nx, ctx);
  if (!y || !atol) goto done;
  if (f->get_states(R.c, N_VGetArrayPointer(y), (size_t)C->nx) != fmi2OK ||
      f->get_nominals(R.c, nom, (size_t)C->nx) != fmi2OK) goto done;
  for (i = 0; i < C->nx; ++i) N_VGetArrayPointer(atol)[i] = C->atol_factor * C->rtol * nom[i];
  mem = CVodeCreate(CV_BDF, ctx);
  if (!mem || CVodeInit(mem, rhs, 0.0, y) || CVodeSVtolerances(mem, C->rtol, atol) || CVodeSetUserData(mem, &R))
    goto done;
  Jm = SUNDenseMatrix(C->nx, C->nx, ctx);
  LS = SUNLinSol_Dense(y, Jm, ctx);
  if (!Jm || !LS || CVodeSetLinearSolver(mem, LS, Jm)) goto done;
  if (C->use_dd && CVodeSetJacFn(mem, jac)) goto done;
  if (C->max_step > 0 && CVodeSetMaxStep(mem, C->max_step)) goto done;
  if (CVodeSetMaxNumSteps(mem, 100000)) goto done;

  for (k = 0; k < n_out; ++k) {
    double tret = 0.0;
    int flag = CVode(mem, (k + 1) * C->dt_out, y, &tret, CV_NORMAL);
    if (flag < 0) { fprintf(stderr, "cvode_host: CVode flag %d at t = %g s\n", flag, tret); break; }
    if (set_inputs(&R, tret) || f->set_states(R.c, N_VGetArrayPointer(y), (size_t)C->nx) != fmi2OK ||
        f->get_real(R.c, &C->vr_F, 1, &F[k]) != fmi2OK) break;
    tout[k] = tret;
  }
  reached = k;
  K->t_end = k ? tout[k - 1] : 0.0;
  CVodeGetNumSteps(mem, &K->steps);
  CVodeGetNumRhsEvals(mem, &K->rhs);
  CVodeGetNumLinRhsEvals(mem, &K->rhs_ls);
  CVodeGetNumJacEvals(mem, &K->jac);
  CVodeGetNumNonlinSolvIters(mem, &K->newton);
  CVodeGetNumNonlinSolvConvFails(mem, &K->newton_fail);
  CVodeGetNumErrTestFails(mem, &K->err_fail);
  CVodeGetNumLinSolvSetups(mem, &K->lsetups);
  K->model_rhs = R.n_rhs;

done:
  if (mem) CVodeFree(&mem);
  if (LS) SUNLinSolFree(LS);
  if (Jm) SUNMatDestroy(Jm);
  if (y) N_VDestroy(y);
  if (atol) N_VDestroy(atol);
  if (ctx) SUNContext_Free(&ctx);
  f->terminate(R.c);
  f->free_instance(R.c);
  if (reached < 0) fprintf(stderr, "cvode_host: setup of the ME instance or of CVODE failed\n");
  return reached;
}

/* Parses "a,b,c" into vr[], at most max; returns the count or -1. */
static int parse_vrs(const char *s, fmi2ValueReference *vr, int max) {
  int n = 0;
  char *end;
  while (*s) {
    unsigned long v = strtoul(s, &end, 10);
    if (end == s || n >= max) return -1;
    vr[n++] = (fmi2ValueReference)v;
    s = *end == ',' ? end + 1 : end;
    if (*end && *end != ',') return -1;
  }
  return n;
}

static int usage(const char *why) {
  fprintf(stderr, "cvode_host: %s\nusage: cvode_host LIB.so RESOURCE_URI GUID --nx N --vr-states S1,.. --vr-ders D1,.. "
                  "[--vr-x 1 --vr-v 2 --vr-a 3 --vr-F 10 --nz 0 --amp-mm 8 --freq-hz 30 --periods 10 --dt-out 1e-3 "
                  "--rtol 1e-5 --atol-factor 1 --jac fd|dd --max-step 1e-3 --repeat 7 --out FILE --set VR=VALUE]\n", why);
  return 2;
}

/* Reads the options after the three positional arguments into C; 0 or usage(). */
static int parse_args(int argc, char **argv, config *C) {
  int i, ns = 0, nd = 0;
  double amp_mm = 8.0, f_hz = 30.0;
  memset(C, 0, sizeof *C);
  C->vr_in[0] = 1; C->vr_in[1] = 2; C->vr_in[2] = 3; C->vr_F = 10;
  C->periods = 10; C->dt_out = 1e-3; C->rtol = 1e-5; C->atol_factor = 1.0; C->max_step = 1e-3; C->repeat = 7;
  if (argc < 4) return usage("missing LIB.so, RESOURCE_URI or GUID");
  C->lib = argv[1]; C->uri = argv[2]; C->guid = argv[3];
  for (i = 4; i < argc; ++i) {
    const char *o = argv[i], *a = i + 1 < argc ? argv[i + 1] : NULL;
    if (!a) return usage(o);
    ++i;
    if (!strcmp(o, "--nx")) C->nx = atoi(a);
    else if (!strcmp(o, "--nz")) C->nz = atoi(a);
    else if (!strcmp(o, "--vr-states")) ns = parse_vrs(a, C->vr_states, MAXN);
    else if (!strcmp(o, "--vr-ders")) nd = parse_vrs(a, C->vr_ders, MAXN);
    else if (!strcmp(o, "--vr-x")) C->vr_in[0] = (fmi2ValueReference)atoi(a);
    else if (!strcmp(o, "--vr-v")) C->vr_in[1] = (fmi2ValueReference)atoi(a);
    else if (!strcmp(o, "--vr-a")) C->vr_in[2] = (fmi2ValueReference)atoi(a);
    else if (!strcmp(o, "--vr-F")) C->vr_F = (fmi2ValueReference)atoi(a);
    else if (!strcmp(o, "--amp-mm")) amp_mm = atof(a);
    else if (!strcmp(o, "--freq-hz")) f_hz = atof(a);
    else if (!strcmp(o, "--periods")) C->periods = atof(a);
    else if (!strcmp(o, "--dt-out")) C->dt_out = atof(a);
    else if (!strcmp(o, "--rtol")) C->rtol = atof(a);
    else if (!strcmp(o, "--atol-factor")) C->atol_factor = atof(a);
    else if (!strcmp(o, "--max-step")) C->max_step = atof(a);
    else if (!strcmp(o, "--repeat")) C->repeat = atoi(a);
    else if (!strcmp(o, "--out")) C->out = a;
    else if (!strcmp(o, "--jac")) {
      if (strcmp(a, "fd") && strcmp(a, "dd")) return usage("--jac takes fd or dd");
      C->use_dd = !strcmp(a, "dd");
    } else if (!strcmp(o, "--set")) {
      char *eq = strchr(a, '=');
      if (!eq || C->nset >= MAXSET) return usage("--set takes VR=VALUE");
      C->set_vr[C->nset] = (fmi2ValueReference)strtoul(a, NULL, 10);
      C->set_val[C->nset++] = atof(eq + 1);
    } else return usage(o);
  }
  if (C->nx < 1 || C->nx > MAXN) return usage("--nx must be 1..16");
  if (ns != C->nx || nd != C->nx) return usage("--vr-states and --vr-ders need --nx value references each");
  if (C->nz != 0) return usage("the FMU declares event indicators; this host has no event iteration");
  if (!(C->rtol > 0 && C->rtol < 1) || !(C->atol_factor > 0) || !(C->dt_out > 0) || !(C->periods > 0) ||
      !(f_hz > 0) || C->max_step < 0 || C->repeat < 0)
    return usage("rtol in (0, 1); atol-factor, dt-out, periods, freq-hz > 0; max-step, repeat >= 0");
  C->A = amp_mm * 1e-3;
  C->w = 2 * M_PI * f_hz;
  C->periods /= f_hz; /* from here on: T in seconds */
  return 0;
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, int n) {
  qsort(v, (size_t)n, sizeof *v, cmp_double);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* Prints the costs of runs of two lengths (times xT, xH over n rounds; last
 * output times tT, tH): the fastest run of each, the steady cost (slope
 * between the fastest of each length, s per simulated s), its median twin,
 * the fixed part and the whole-run cost of the full length. */
static void print_cost(const char *pre, double *xT, double *xH, int n, double tT, double tH) {
  double mT = xT[0], mH = xH[0], dL = tT - tH, steady;
  int r;
  for (r = 1; r < n; ++r) { mT = fmin(mT, xT[r]); mH = fmin(mH, xH[r]); }
  steady = (mT - mH) / dL;
  printf("%sfull_s %.9g\n%shalf_s %.9g\n%ssteady_s_per_s %.9g\n", pre, mT, pre, mH, pre, steady);
  printf("%smedian_steady_s_per_s %.9g\n", pre, (median(xT, n) - median(xH, n)) / dL);
  printf("%sfixed_s %.9g\n%swhole_s_per_s %.9g\n", pre, mT - steady * tT, pre, mT / tT);
}

#define GET(field, name)                                              \
  f.field = (name##TYPE *)dlsym(h, #name);                            \
  if (!f.field) { fprintf(stderr, "cvode_host: missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
  config C;
  api f;
  counters K, Kh;
  void *h;
  double *tout, *F, *wT, *wH, *cT, *cH;
  int n_out, r, got, i;
  if (parse_args(argc, argv, &C)) return 2;
  h = dlopen(C.lib, RTLD_NOW | RTLD_LOCAL);
  if (!h) { fprintf(stderr, "cvode_host: %s\n", dlerror()); return 2; }
  GET(instantiate, fmi2Instantiate) GET(free_instance, fmi2FreeInstance) GET(setup, fmi2SetupExperiment)
  GET(enter_init, fmi2EnterInitializationMode) GET(exit_init, fmi2ExitInitializationMode)
  GET(new_discrete, fmi2NewDiscreteStates) GET(enter_cont, fmi2EnterContinuousTimeMode) GET(terminate, fmi2Terminate)
  GET(set_real, fmi2SetReal) GET(get_real, fmi2GetReal) GET(set_time, fmi2SetTime)
  GET(set_states, fmi2SetContinuousStates) GET(get_states, fmi2GetContinuousStates) GET(get_ders, fmi2GetDerivatives)
  GET(get_nominals, fmi2GetNominalsOfContinuousStates) GET(dir_der, fmi2GetDirectionalDerivative)
  n_out = (int)floor(C.periods / C.dt_out + 0.5);
  tout = (double *)calloc((size_t)n_out + 1, sizeof(double));
  F = (double *)calloc((size_t)n_out + 1, sizeof(double));
  wT = (double *)calloc((size_t)C.repeat + 1, sizeof(double));
  wH = (double *)calloc((size_t)C.repeat + 1, sizeof(double));
  cT = (double *)calloc((size_t)C.repeat + 1, sizeof(double));
  cH = (double *)calloc((size_t)C.repeat + 1, sizeof(double));
  if (!tout || !F || !wT || !wH || !cT || !cH) return 2;
  printf("sundials %s\njac %s\nrtol %.6g\natol_factor %.6g\nmax_step %.6g\n", SUNDIALS_VERSION,
         C.use_dd ? "dd" : "fd", C.rtol, C.atol_factor, C.max_step);
  if (C.repeat == 0) {
    got = run_once(&f, &C, C.periods, tout, F, &K);
  } else {
    got = 0;
    for (r = 0; r < C.repeat; ++r) {
      double w0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
      if (run_once(&f, &C, C.periods / 2, tout, F, &Kh) < 0) return 1;
      wH[r] = clock_s(CLOCK_MONOTONIC) - w0;
      cH[r] = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
      w0 = clock_s(CLOCK_MONOTONIC);
      c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
      got = run_once(&f, &C, C.periods, tout, F, &K);
      wT[r] = clock_s(CLOCK_MONOTONIC) - w0;
      cT[r] = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
      if (got < 0) return 1;
    }
    print_cost("", wT, wH, C.repeat, K.t_end, Kh.t_end);
    print_cost("cpu_", cT, cH, C.repeat, K.t_end, Kh.t_end);
    printf("steady_steps_per_period %.6g\nsteady_model_rhs_per_s %.6g\n",
           (double)(K.steps - Kh.steps) / (K.t_end - Kh.t_end) / (C.w / (2 * M_PI)),
           (double)(K.model_rhs - Kh.model_rhs) / (K.t_end - Kh.t_end));
  }
  if (got < n_out) { fprintf(stderr, "cvode_host: reached %d of %d output points\n", got < 0 ? 0 : got, n_out); return 1; }
  printf("outputs %d\nt_end_full %.9g\nt_end_half %.9g\n", got, K.t_end, C.repeat ? Kh.t_end : 0.0);
  printf("steps %ld\nrhs %ld\nrhs_fd_jac %ld\njac %ld\nnewton %ld\nnewton_fail %ld\nerr_fail %ld\nlsetups %ld\n"
         "model_rhs %ld\n", K.steps, K.rhs, K.rhs_ls, K.jac, K.newton, K.newton_fail, K.err_fail, K.lsetups, K.model_rhs);
  if (C.out) {
    FILE *o = fopen(C.out, "w");
    if (!o) { fprintf(stderr, "cvode_host: cannot write %s\n", C.out); return 2; }
    for (i = 0; i < got; ++i) fprintf(o, "%.17g %.17g\n", tout[i], F[i]);
    fclose(o);
  }
  free(tout); free(F); free(wT); free(wH); free(cT); free(cH);
  dlclose(h);
  return 0;
}
