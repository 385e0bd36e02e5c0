/* SPDX-License-Identifier: Apache-2.0 */
/*
 * host.c: a small FMI 2 co-simulation host for leak and state checks.
 *
 *   host LIB.so RESOURCE_URI GUID [N_STEPS] [--bench]
 *
 * Loads the FMU binary with dlopen, instantiates four dampers with different
 * K1 and gas preload (with --bench: four of the definition's own damper), steps
 * them alternately on an 8 mm @ 30 Hz sine at 1 ms with input derivatives,
 * gets/sets/serializes the FMU state and checks that a restored run repeats bit
 * for bit, resets and re-runs one instance (with the parameters of its first
 * run), feeds bad calls (x, T_ambient), steps once with a T_ambient rate, and frees everything.  Run under valgrind by tests/test_fmu.py.
 * With --bench it prints the mean cost of one fmi2DoStep in microseconds.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define NI 4
#define GET(name) \
  name##TYPE *name = (name##TYPE *)dlsym(h, #name); \
  if (!name) { \
    fprintf(stderr, "missing %s\n", #name); \
    return 2; \
  }

static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
  (void)env;
  if (getenv("HOST_QUIET")) return;
  fprintf(stderr, "[%s %d %s] %s\n", inst, (int)st, cat ? cat : "", msg);
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
  void *h;
  fmi2Component c[NI];
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  const fmi2ValueReference vin[2] = {1, 2}, vF = 10, vK1 = 200, vpre = 222, vTamb = 4;
  const fmi2Integer ord[2] = {1, 1};
  const double A = 8e-3, w = 2 * M_PI * 30.0, dt = 1e-3;
  double K1[NI] = {0.8, 1.0, 1.2, 1.0}, pre[NI] = {6e5, 6e5, 6e5, 3e5};
  int nsteps = argc > 4 ? atoi(argv[4]) : 200, bench = argc > 5 && strcmp(argv[5], "--bench") == 0;
  int i, k, fails = 0;
  double F1[NI], F2[NI], t0;
  if (argc < 4) {
    fprintf(stderr, "usage: host LIB RESOURCE_URI GUID [N] [--bench]\n");
    return 2;
  }
  h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!h) {
    fprintf(stderr, "%s\n", dlerror());
    return 2;
  }
  {
    GET(fmi2Instantiate)
    GET(fmi2FreeInstance)
    GET(fmi2SetupExperiment)
    GET(fmi2EnterInitializationMode)
    GET(fmi2ExitInitializationMode)
    GET(fmi2SetReal)
    GET(fmi2GetReal)
    GET(fmi2DoStep)
    GET(fmi2Reset)
    GET(fmi2SetRealInputDerivatives)
    GET(fmi2GetFMUstate)
    GET(fmi2SetFMUstate)
    GET(fmi2FreeFMUstate)
    GET(fmi2SerializedFMUstateSize)
    GET(fmi2SerializeFMUstate)
    GET(fmi2DeSerializeFMUstate)
    GET(fmi2Terminate)
    GET(fmi2GetRealOutputDerivatives)
    fmi2FMUstate st = NULL, st2 = NULL;
    size_t sz = 0;
    fmi2Byte *bytes;
    double t;
    char name[16];

    for (i = 0; i < NI; ++i) {
      snprintf(name, sizeof name, "damper%d", i);
      c[i] = fmi2Instantiate(name, fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
      if (!c[i]) {
        fprintf(stderr, "instantiate failed\n");
        return 1;
      }
      fmi2SetupExperiment(c[i], fmi2False, 0, 0.0, fmi2False, 0);
      if (!bench) { /* different dampers; --bench times the definition's own damper, whose accuracy
                     * benchmarks/bench_fmu.py measures */
        fmi2SetReal(c[i], &vK1, 1, &K1[i]);
        fmi2SetReal(c[i], &vpre, 1, &pre[i]);
      }
      fmi2EnterInitializationMode(c[i]);
      fmi2ExitInitializationMode(c[i]);
    }
    t0 = now();
    for (k = 0; k < nsteps; ++k) {
      double tk = k * dt, u[2] = {A * sin(w * tk), A * w * cos(w * tk)}, du[2] = {A * w * cos(w * tk), -A * w * w * sin(w * tk)};
      for (i = 0; i < NI; ++i) {
        fmi2SetReal(c[i], vin, 2, u);
        fmi2SetRealInputDerivatives(c[i], vin, 2, ord, du);
        if (fmi2DoStep(c[i], tk, dt, fmi2True) != fmi2OK) {
          fprintf(stderr, "doStep failed\n");
          return 1;
        }
      }
      if (k == nsteps / 2) {
        fmi2GetFMUstate(c[0], &st);
        fmi2SerializedFMUstateSize(c[0], st, &sz);
        bytes = (fmi2Byte *)malloc(sz);
        fmi2SerializeFMUstate(c[0], st, bytes, sz);
        fmi2DeSerializeFMUstate(c[0], bytes, sz, &st2);
        free(bytes);
      }
    }
    if (bench) {
      double el = now() - t0;
      printf("doStep_us %.3f\n", 1e6 * el / (nsteps * NI));
    }
    for (i = 0; i < NI; ++i) fmi2GetReal(c[i], &vF, 1, &F1[i]);
    {
      double dF;
      fmi2Integer o1 = 1;
      if (fmi2GetRealOutputDerivatives(c[0], &vF, 1, &o1, &dF) != fmi2OK || !isfinite(dF)) fails++;
    }
    /* roll instance 0 back to the deserialized mid-run state and repeat */
    fmi2SetFMUstate(c[0], st2);
    for (k = nsteps / 2 + 1; k < nsteps; ++k) {
      double tk = k * dt, u[2] = {A * sin(w * tk), A * w * cos(w * tk)}, du[2] = {A * w * cos(w * tk), -A * w * w * sin(w * tk)};
      fmi2SetReal(c[0], vin, 2, u);
      fmi2SetRealInputDerivatives(c[0], vin, 2, ord, du);
      fmi2DoStep(c[0], tk, dt, fmi2True);
    }
    fmi2GetReal(c[0], &vF, 1, &F2[0]);
    if (F2[0] != F1[0]) {
      fprintf(stderr, "state restore: %.17g != %.17g\n", F2[0], F1[0]);
      fails++;
    }
    fmi2FreeFMUstate(c[0], &st);
    fmi2FreeFMUstate(c[0], &st2);
    /* bad calls: never crash, return fmi2Error */
    {
      double bad = NAN, far = 1.0, cold = -5.0, ok = 300.0, Tr = 1.0, Tback = 0;
      fmi2Integer o1 = 1;
      if (fmi2SetReal(c[1], vin, 1, &bad) != fmi2Error) fails++;
      if (fmi2SetReal(c[1], vin, 1, &far) != fmi2Error) fails++;
      /* the T_ambient input (K): NaN and <= 0 K are errors; a good value with a rate is taken */
      if (fmi2SetReal(c[1], &vTamb, 1, &bad) != fmi2Error) fails++;
      if (fmi2SetReal(c[1], &vTamb, 1, &cold) != fmi2Error) fails++;
      if (fmi2SetRealInputDerivatives(c[1], &vTamb, 1, &o1, &bad) != fmi2Error) fails++;
      if (fmi2SetReal(c[1], &vTamb, 1, &ok) != fmi2OK) fails++;
      if (fmi2SetRealInputDerivatives(c[1], &vTamb, 1, &o1, &Tr) != fmi2OK) fails++;
      if (fmi2DoStep(c[1], nsteps * dt, dt, fmi2True) != fmi2OK) fails++;
      if (fmi2GetReal(c[1], &vTamb, 1, &Tback) != fmi2OK || fabs(Tback - (ok + Tr * dt)) > 1e-9) fails++;
      if (fmi2DoStep(c[1], (nsteps + 1) * dt, -1e-3, fmi2True) != fmi2Error) fails++;
      if (fmi2EnterInitializationMode(c[1]) != fmi2Error) fails++;
      if (fmi2DoStep(NULL, 0, dt, fmi2True) != fmi2Error) fails++;
      if (fmi2Instantiate("x", fmi2CoSimulation, "wrong-guid", argv[2], &cb, 0, 0) != NULL) fails++;
    }
    /* reset one instance and run it again from the start: same as a fresh run */
    fmi2Reset(c[3]);
    fmi2SetupExperiment(c[3], fmi2False, 0, 0.0, fmi2False, 0);
    if (!bench) { /* the parameters of the first run: --bench left the definition's own */
      fmi2SetReal(c[3], &vK1, 1, &K1[3]);
      fmi2SetReal(c[3], &vpre, 1, &pre[3]);
    }
    fmi2EnterInitializationMode(c[3]);
    fmi2ExitInitializationMode(c[3]);
    for (k = 0; k < nsteps; ++k) {
      double tk = k * dt, u[2] = {A * sin(w * tk), A * w * cos(w * tk)}, du[2] = {A * w * cos(w * tk), -A * w * w * sin(w * tk)};
      fmi2SetReal(c[3], vin, 2, u);
      fmi2SetRealInputDerivatives(c[3], vin, 2, ord, du);
      fmi2DoStep(c[3], tk, dt, fmi2True);
    }
    fmi2GetReal(c[3], &vF, 1, &F2[3]);
    if (F2[3] != F1[3]) {
      fprintf(stderr, "reset run: %.17g != %.17g\n", F2[3], F1[3]);
      fails++;
    }
    t = 0;
    (void)t;
    for (i = 0; i < NI; ++i) {
      fmi2Terminate(c[i]);
      fmi2FreeInstance(c[i]);
      printf("F%d %.10g\n", i, F1[i]);
    }
  }
  dlclose(h);
  printf("fails %d\n", fails);
  return fails ? 1 : 0;
}
