/* SPDX-License-Identifier: Apache-2.0 */
/*
 * fmi3_damper.c: FMI 3.0 Model Exchange + Co-Simulation entry points of a
 * damperlab damper (a thin layer onto dl_fmu.c).  Compiling with
 * FMI3_FUNCTION_PREFIX defined renames every fmi3* entry point through
 * fmi3Functions.h (static linking of source FMUs).
 *
 * Intermediate update (providesIntermediateUpdate="true"): FMI 3 has no
 * fmi3SetInputDerivatives.  A host that passes an intermediateUpdate callback
 * to fmi3InstantiateCoSimulation is called back at the end of each of the
 * integrator's own steps inside fmi3DoStep, and may set x, v, a and T_ambient
 * there (dl_fmu.c, step_with_intermediate_updates).  Without the callback the
 * FMU moves x at the rate v and holds v over the step, and keeps x continuous
 * across steps.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "dl_fmu_config.h"
#include "dl_fmu.h"

#ifndef DL_FMU_GUID
#define DL_FMU_GUID ""
#endif

typedef struct {
  dlf *F;
  fmi3InstanceEnvironment env;
  fmi3LogMessageCallback log;
  fmi3IntermediateUpdateCallback iu;
} ctx3;

/* dlf's intermediate-update hook: the host may set inputs and get outputs;
 * early return is not offered (canReturnEarly = false). */
static void iu_fmi3(void *ctx, double t) {
  ctx3 *c = (ctx3 *)ctx;
  fmi3Boolean early = fmi3False;
  fmi3Float64 t_early = t;
  c->iu(c->env, t, fmi3True, fmi3True, fmi3True, fmi3False, &early, &t_early);
}

static void log_fmi3(void *ctx, const char *instance, int status, const char *category, const char *msg) {
  ctx3 *c = (ctx3 *)ctx;
  (void)instance;
  if (c && c->log) c->log(c->env, (fmi3Status)status, category, msg);
}

#define INST(c) \
  ctx3 *C_ = (ctx3 *)(c); \
  dlf *F = C_ ? C_->F : NULL; \
  if (!F) return fmi3Error

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t n, const fmi3String categories[]) {
  INST(c);
  (void)n;
  (void)categories;
  F->logging_on = loggingOn ? 1 : 0;
  return fmi3OK;
}

static fmi3Instance make(fmi3String name, int kind, fmi3String token, fmi3String resourcePath,
                         fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
  ctx3 *c;
  if (!name || !name[0]) {
    if (log) log(env, fmi3Error, "logStatusError", "instantiate: missing instance name");
    return NULL;
  }
  if (!token || strcmp(token, DL_FMU_GUID) != 0) {
    if (log) log(env, fmi3Error, "logStatusError", "instantiate: instantiationToken does not match this binary");
    return NULL;
  }
  if (!resourcePath) {
    if (log) log(env, fmi3Error, "logStatusError", "instantiate: no resource path");
    return NULL;
  }
  c = (ctx3 *)calloc(1, sizeof(ctx3));
  if (!c) return NULL;
  c->env = env;
  c->log = log;
  {
    char path[4096];
    /* FMI 3 passes a plain path: used as it is, never percent-decoded */
    if (dlf_plain_path(resourcePath, path, sizeof path)) {
      if (log) log(env, fmi3Error, "logStatusError", "instantiate: resource path empty or too long");
      free(c);
      return NULL;
    }
    c->F = dlf_new(name, kind, path, log_fmi3, c, loggingOn ? 1 : 0, NULL, NULL);
  }
  if (!c->F) {
    free(c);
    return NULL;
  }
  c->F->fmi_version = 3;
  return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
  (void)visible;
  return make(instanceName, DLF_ME, instantiationToken, resourcePath, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
  ctx3 *c;
  (void)visible;
  (void)eventModeUsed;
  (void)earlyReturnAllowed;
  (void)requiredIntermediateVariables;
  (void)nRequiredIntermediateVariables;
  c = (ctx3 *)make(instanceName, DLF_CS, instantiationToken, resourcePath, loggingOn, instanceEnvironment, logMessage);
  if (c && intermediateUpdate) {
    c->iu = intermediateUpdate;
    c->F->iu = iu_fmi3;
    c->F->iu_ctx = c;
  }
  return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
  (void)instanceName;
  (void)instantiationToken;
  (void)resourcePath;
  (void)visible;
  (void)loggingOn;
  (void)clockUpdate;
  (void)lockPreemption;
  (void)unlockPreemption;
  if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "scheduled execution is not supported");
  return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
  ctx3 *C_ = (ctx3 *)c;
  if (!C_) return;
  dlf_free(C_->F);
  free(C_);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  INST(c);
  (void)stopTimeDefined;
  (void)stopTime;
  if (dlf_mode_check(F, "fmi3EnterInitializationMode", DLF_M(DLF_INSTANTIATED))) return fmi3Error;
  if (toleranceDefined && isfinite(tolerance) && tolerance > 0 && tolerance < 1) F->d.rtol = tolerance;
  if (dlf_setup(F, startTime)) return fmi3Error;
  return (fmi3Status)dlf_enter_init(F);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
  INST(c);
  return (fmi3Status)dlf_exit_init(F);
}
fmi3Status fmi3EnterEventMode(fmi3Instance c) {
  INST(c);
  if (F->kind != DLF_ME || dlf_mode_check(F, "fmi3EnterEventMode", DLF_M(DLF_EVENT) | DLF_M(DLF_CONT))) return fmi3Error;
  F->d.mode = DLF_EVENT;
  return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) {
  INST(c);
  return (fmi3Status)dlf_terminate(F);
}
fmi3Status fmi3Reset(fmi3Instance c) {
  INST(c);
  return (fmi3Status)dlf_reset(F);
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[], size_t nValues) {
  INST(c);
  if (nValues != nvr) {
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3GetFloat64: scalar variables only");
    return fmi3Error;
  }
  return (fmi3Status)dlf_get_real(F, vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[], size_t nValues) {
  INST(c);
  if (nValues != nvr) {
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3SetFloat64: scalar variables only");
    return fmi3Error;
  }
  return (fmi3Status)dlf_set_real(F, vr, nvr, values);
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[], size_t nValues) {
  int tmp;
  size_t k;
  INST(c);
  if (nValues != nvr || (nvr && (!vr || !values))) return fmi3Error;
  for (k = 0; k < nvr; ++k) {
    if (dlf_get_bool(F, vr + k, 1, &tmp)) return fmi3Error;
    values[k] = tmp ? fmi3True : fmi3False;
  }
  return fmi3OK;
}

/* types this FMU does not have */
#define NO_TYPE(Name, T) \
  fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nValues) { \
    INST(c); \
    (void)vr; \
    (void)values; \
    (void)nValues; \
    if (nvr == 0) return fmi3OK; \
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3Get" #Name ": the FMU has no such variables"); \
    return fmi3Error; \
  } \
  fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t nValues) { \
    INST(c); \
    (void)vr; \
    (void)values; \
    (void)nValues; \
    if (nvr == 0) return fmi3OK; \
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3Set" #Name ": the FMU has no such variables"); \
    return fmi3Error; \
  }
NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(Int32, fmi3Int32)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(String, fmi3String)

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[], size_t nValues) {
  INST(c);
  (void)vr;
  (void)values;
  (void)nValues;
  if (nvr == 0) return fmi3OK;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3SetBoolean: no settable Boolean variables");
  return fmi3Error;
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
  INST(c);
  (void)vr;
  (void)valueSizes;
  (void)values;
  (void)nValues;
  return nvr ? fmi3Error : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
  INST(c);
  (void)vr;
  (void)valueSizes;
  (void)values;
  (void)nValues;
  return nvr ? fmi3Error : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
  INST(c);
  (void)vr;
  (void)values;
  return nvr ? fmi3Error : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
  INST(c);
  (void)vr;
  (void)values;
  return nvr ? fmi3Error : fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
  INST(c);
  (void)vr;
  (void)n;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3GetNumberOfVariableDependencies: not provided");
  return fmi3Error;
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
  INST(c);
  (void)dependent;
  (void)elementIndicesOfDependent;
  (void)independents;
  (void)elementIndicesOfIndependents;
  (void)dependencyKinds;
  (void)nDependencies;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3GetVariableDependencies: not provided");
  return fmi3Error;
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
  void *s;
  INST(c);
  if (!state) return fmi3Error;
  s = dlf_state_get(F, *state);
  if (!s) return fmi3Error;
  *state = s;
  return fmi3OK;
}
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
  INST(c);
  return (fmi3Status)dlf_state_set(F, state);
}
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
  INST(c);
  if (!state) return fmi3Error;
  if (dlf_state_free(F, *state)) return fmi3Error;
  *state = NULL;
  return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
  INST(c);
  (void)state;
  if (!size) return fmi3Error;
  *size = dlf_serialized_size();
  return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte serializedState[], size_t size) {
  INST(c);
  return (fmi3Status)dlf_serialize(F, state, (unsigned char *)serializedState, size);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size, fmi3FMUState *state) {
  INST(c);
  return (fmi3Status)dlf_deserialize_into(F, (const unsigned char *)serializedState, size, (void **)state);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
  INST(c);
  if (nSeed != nKnowns || nSensitivity != nUnknowns) return fmi3Error;
  return (fmi3Status)dlf_directional(F, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity);
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
  INST(c);
  (void)unknowns;
  (void)nUnknowns;
  (void)knowns;
  (void)nKnowns;
  (void)seed;
  (void)nSeed;
  (void)sensitivity;
  (void)nSensitivity;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3GetAdjointDerivative: not provided");
  return fmi3Error;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
  INST(c);
  return fmi3Error;
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
  INST(c);
  return fmi3Error;
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 i[], fmi3IntervalQualifier q[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)i;
  (void)q;
  return fmi3Error;
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 a[], fmi3UInt64 b[], fmi3IntervalQualifier q[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)a;
  (void)b;
  (void)q;
  return fmi3Error;
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)s;
  return fmi3Error;
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 a[], fmi3UInt64 b[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)a;
  (void)b;
  return fmi3Error;
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 i[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)i;
  return fmi3Error;
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 a[], const fmi3UInt64 b[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)a;
  (void)b;
  return fmi3Error;
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)s;
  return fmi3Error;
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 a[], const fmi3UInt64 b[]) {
  INST(c);
  (void)vr;
  (void)n;
  (void)a;
  (void)b;
  return fmi3Error;
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
  INST(c);
  return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
  INST(c);
  if (dlf_mode_check(F, "fmi3UpdateDiscreteStates", DLF_M(DLF_EVENT) | DLF_M(DLF_STEP))) return fmi3Error;
  if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
  if (terminateSimulation) *terminateSimulation = fmi3False;
  if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
  if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
  if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
  if (nextEventTime) *nextEventTime = 0.0;
  return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
  INST(c);
  if (F->kind != DLF_ME || dlf_mode_check(F, "fmi3EnterContinuousTimeMode", DLF_M(DLF_EVENT))) return fmi3Error;
  F->d.mode = DLF_CONT;
  return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
  INST(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!enterEventMode || !terminateSimulation) return fmi3Error;
  if (dlf_mode_check(F, "fmi3CompletedIntegratorStep", DLF_M(DLF_CONT))) return fmi3Error;
  *enterEventMode = fmi3False;
  *terminateSimulation = fmi3False;
  return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
  INST(c);
  return (fmi3Status)dlf_set_time(F, time);
}
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
  INST(c);
  return (fmi3Status)dlf_set_states(F, x, n);
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
  INST(c);
  return (fmi3Status)dlf_get_derivatives(F, dx, n);
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
  INST(c);
  (void)z;
  return n ? fmi3Error : fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
  INST(c);
  return (fmi3Status)dlf_get_states(F, x, n);
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
  INST(c);
  return (fmi3Status)dlf_get_nominals(F, x, n);
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
  INST(c);
  if (!n) return fmi3Error;
  *n = 0;
  return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
  INST(c);
  if (!n) return fmi3Error;
  *n = (size_t)dlf_n_states(F);
  return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
  INST(c);
  if (F->kind != DLF_CS || dlf_mode_check(F, "fmi3EnterStepMode", DLF_M(DLF_STEP))) return fmi3Error;
  return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
  int ord[64];
  size_t k;
  INST(c);
  if (nValues != nvr || nvr > 64 || (nvr && !orders)) return fmi3Error;
  for (k = 0; k < nvr; ++k) ord[k] = (int)orders[k];
  return (fmi3Status)dlf_get_output_derivatives(F, vr, nvr, ord, values);
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
  int rc;
  INST(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (F->kind != DLF_CS) {
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi3DoStep: instantiated for Model Exchange");
    return fmi3Error;
  }
  rc = dlf_do_step(F, currentCommunicationPoint, communicationStepSize);
  if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
  if (terminateSimulation) *terminateSimulation = fmi3False;
  if (earlyReturn) *earlyReturn = fmi3False;
  if (lastSuccessfulTime) *lastSuccessfulTime = dl_solver_time(&F->d.S);
  return (fmi3Status)rc;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
  INST(c);
  (void)clockReference;
  (void)activationTime;
  return fmi3Error;
}
