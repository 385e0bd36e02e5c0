/* SPDX-License-Identifier: Apache-2.0 */
/*
 * two_static.c: a host that links two damper source FMUs statically into one
 * program (a front and a rear damper), compiled with
 *   -DFMI2_FUNCTION_PREFIX=<ident>_  for each FMU's sources.
 * It steps both in CS at 1 ms on the same 8 mm @ 30 Hz sine (input
 * derivatives set) and prints "F_A F_B" at the end of each step.
 * The test (tests/test_fmu.py) compares the forces with each binary FMU run
 * on its own.  Names: PFX_A / PFX_B are the two model identifiers; GUID_A /
 * GUID_B their tokens; RES_A / RES_B their resource URIs; VR_X, VR_V, VR_F the
 * value references of x, v and F (the same in every damperlab FMU).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define DECL(P) \
  fmi2InstantiateTYPE CAT(P, fmi2Instantiate); \
  fmi2SetupExperimentTYPE CAT(P, fmi2SetupExperiment); \
  fmi2EnterInitializationModeTYPE CAT(P, fmi2EnterInitializationMode); \
  fmi2ExitInitializationModeTYPE CAT(P, fmi2ExitInitializationMode); \
  fmi2SetRealTYPE CAT(P, fmi2SetReal); \
  fmi2GetRealTYPE CAT(P, fmi2GetReal); \
  fmi2SetRealInputDerivativesTYPE CAT(P, fmi2SetRealInputDerivatives); \
  fmi2DoStepTYPE CAT(P, fmi2DoStep); \
  fmi2TerminateTYPE CAT(P, fmi2Terminate); \
  fmi2FreeInstanceTYPE CAT(P, fmi2FreeInstance);
DECL(PFX_A)
DECL(PFX_B)

static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat,
                   fmi2String msg, ...) {
  (void)env;
  (void)cat;
  (void)st;
  fprintf(stderr, "[%s] %s\n", inst, msg);
}

#define RUN(P, c, guid, res) \
  c = CAT(P, fmi2Instantiate)(#P, fmi2CoSimulation, guid, res, &cb, fmi2False, fmi2False); \
  if (!c) { \
    fprintf(stderr, "instantiate " #P " failed\n"); \
    return 1; \
  } \
  CAT(P, fmi2SetupExperiment) \
  (c, fmi2False, 0, 0.0, fmi2False, 0); \
  CAT(P, fmi2EnterInitializationMode) \
  (c); \
  CAT(P, fmi2SetReal) \
  (c, vin, 2, u0); \
  CAT(P, fmi2ExitInitializationMode) \
  (c);

int main(void) {
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  const fmi2ValueReference vin[2] = {VR_X, VR_V}, vF = VR_F;
  const fmi2Integer ord[2] = {1, 1};
  const double A = 8e-3, w = 2 * 3.14159265358979323846 * 30.0, h = 1e-3;
  double u0[2] = {0.0, A * w};
  fmi2Component a, b;
  int k;
  RUN(PFX_A, a, GUID_A, RES_A)
  RUN(PFX_B, b, GUID_B, RES_B)
  for (k = 0; k < 100; ++k) {
    double t = k * h, u[2] = {A * sin(w * t), A * w * cos(w * t)}, du[2] = {A * w * cos(w * t), -A * w * w * sin(w * t)};
    double Fa, Fb;
    CAT(PFX_A, fmi2SetReal)
    (a, vin, 2, u);
    CAT(PFX_A, fmi2SetRealInputDerivatives)
    (a, vin, 2, ord, du);
    CAT(PFX_B, fmi2SetReal)
    (b, vin, 2, u);
    CAT(PFX_B, fmi2SetRealInputDerivatives)
    (b, vin, 2, ord, du);
    if (CAT(PFX_A, fmi2DoStep)(a, t, h, fmi2True) != fmi2OK || CAT(PFX_B, fmi2DoStep)(b, t, h, fmi2True) != fmi2OK) {
      fprintf(stderr, "doStep failed at step %d\n", k);
      return 1;
    }
    CAT(PFX_A, fmi2GetReal)
    (a, &vF, 1, &Fa);
    CAT(PFX_B, fmi2GetReal)
    (b, &vF, 1, &Fb);
    printf("%.17g %.17g\n", Fa, Fb);
  }
  CAT(PFX_A, fmi2Terminate)
  (a);
  CAT(PFX_A, fmi2FreeInstance)
  (a);
  CAT(PFX_B, fmi2Terminate)
  (b);
  CAT(PFX_B, fmi2FreeInstance)
  (b);
  return 0;
}
