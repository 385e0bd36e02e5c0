/* SPDX-License-Identifier: Apache-2.0 */
/*
 * fmi2_damper.c: FMI 2.0 Model Exchange + Co-Simulation entry points of a
 * damperlab damper.  A thin translation layer onto dl_fmu.c; the FMI headers
 * (fmi2Functions.h, from the FMI standard) come from the importer or FMPy.
 * Compiling with FMI2_FUNCTION_PREFIX defined (static linking of source FMUs)
 * renames every fmi2* entry point through fmi2Functions.h.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
/* The standard fmi2Functions.h prepends FMI2_FUNCTION_PREFIX through
 * fmi2FullName; some copies (FMPy's) always define it as the bare name.  The
 * entry points below expand fmi2FullName at their definition, so this makes
 * the prefix work with either header. */
#ifdef FMI2_FUNCTION_PREFIX
#undef fmi2FullName
#define DL_FMI2_PASTE(a, b) a##b
#define DL_FMI2_PASTE2(a, b) DL_FMI2_PASTE(a, b)
#define fmi2FullName(name) DL_FMI2_PASTE2(FMI2_FUNCTION_PREFIX, name)
#endif
#include "dl_fmu_config.h"
#include "dl_fmu.h"

#ifndef DL_FMU_GUID
#define DL_FMU_GUID ""
#endif

typedef struct {
  dlf *F;
  fmi2CallbackFunctions cb;
  int has_cb;
} ctx2;

/* one instance = one dlf plus the FMI 2 callbacks; dlf->log_ctx points here */
static void log_fmi2(void *ctx, const char *instance, int status, const char *category, const char *msg) {
  ctx2 *c = (ctx2 *)ctx;
  char esc[1024];
  size_t i, o = 0;
  if (!c || !c->has_cb || !c->cb.logger) return;
  for (i = 0; msg[i] && o + 2 < sizeof esc; ++i) {
    if (msg[i] == '%') esc[o++] = '%';
    esc[o++] = msg[i];
  }
  esc[o] = 0;
  c->cb.logger(c->cb.componentEnvironment, instance, (fmi2Status)status, category, esc);
}

#define INST(c) \
  ctx2 *C_ = (ctx2 *)(c); \
  dlf *F = C_ ? C_->F : NULL; \
  if (!F) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
  INST(c);
  (void)n;
  (void)categories;
  F->logging_on = loggingOn ? 1 : 0;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
  ctx2 tmp, *c;
  char path[4096];
  void *(*cal)(size_t, size_t) = calloc;
  void (*fre)(void *) = free;
  (void)visible;
  memset(&tmp, 0, sizeof tmp);
  if (functions) {
    tmp.cb = *functions;
    tmp.has_cb = 1;
  }
  if (tmp.has_cb && tmp.cb.allocateMemory && tmp.cb.freeMemory) {
    cal = tmp.cb.allocateMemory;
    fre = tmp.cb.freeMemory;
  }
#define EARLY(msg_) \
  do { \
    if (tmp.has_cb && tmp.cb.logger) \
      tmp.cb.logger(tmp.cb.componentEnvironment, instanceName ? instanceName : "?", fmi2Error, \
                    "logStatusError", msg_); \
    return NULL; \
  } while (0)
  if (!instanceName || !instanceName[0]) EARLY("fmi2Instantiate: missing instance name");
  if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) EARLY("fmi2Instantiate: unknown FMU type");
  if (!fmuGUID || strcmp(fmuGUID, DL_FMU_GUID) != 0)
    EARLY("fmi2Instantiate: GUID does not match this binary (modelDescription.xml and binary differ)");
  if (!fmuResourceLocation || dlf_uri_to_path(fmuResourceLocation, path, sizeof path))
    EARLY("fmi2Instantiate: cannot use the resource location (file: URI expected)");
  c = (ctx2 *)cal(1, sizeof(ctx2));
  if (!c) EARLY("fmi2Instantiate: out of memory");
  *c = tmp;
  c->F = dlf_new(instanceName, fmuType == fmi2CoSimulation ? DLF_CS : DLF_ME, path, log_fmi2, c,
                 loggingOn ? 1 : 0, cal, fre);
  if (!c->F) {
    fre(c);
    return NULL;
  }
  c->F->fmi_version = 2;
  return c;
#undef EARLY
}

void fmi2FreeInstance(fmi2Component c) {
  ctx2 *C_ = (ctx2 *)c;
  void (*fre)(void *);
  if (!C_) return;
  fre = C_->F ? C_->F->free_fn : free;
  dlf_free(C_->F);
  fre(C_);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  INST(c);
  (void)stopTimeDefined;
  (void)stopTime;
  if (dlf_mode_check(F, "fmi2SetupExperiment", DLF_M(DLF_INSTANTIATED))) return fmi2Error;
  if (toleranceDefined && isfinite(tolerance) && tolerance > 0 && tolerance < 1) F->d.rtol = tolerance;
  return (fmi2Status)dlf_setup(F, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  INST(c);
  return (fmi2Status)dlf_enter_init(F);
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  INST(c);
  return (fmi2Status)dlf_exit_init(F);
}
fmi2Status fmi2Terminate(fmi2Component c) {
  INST(c);
  return (fmi2Status)dlf_terminate(F);
}
fmi2Status fmi2Reset(fmi2Component c) {
  INST(c);
  return (fmi2Status)dlf_reset(F);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
  INST(c);
  return (fmi2Status)dlf_get_real(F, vr, n, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
  INST(c);
  (void)value;
  if (n == 0) return fmi2OK;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2GetInteger: the FMU has no Integer variables (vr %u)", vr ? vr[0] : 0u);
  return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
  int tmp[16];
  size_t k, m;
  INST(c);
  if (n && (!vr || !value)) return fmi2Error;
  for (k = 0; k < n; k += m) {
    size_t j;
    m = n - k > 16 ? 16 : n - k;
    if (dlf_get_bool(F, vr + k, m, tmp)) return fmi2Error;
    for (j = 0; j < m; ++j) value[k + j] = tmp[j] ? fmi2True : fmi2False;
  }
  return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
  INST(c);
  (void)vr;
  (void)value;
  if (n == 0) return fmi2OK;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2GetString: the FMU has no String variables");
  return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
  INST(c);
  return (fmi2Status)dlf_set_real(F, vr, n, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
  INST(c);
  (void)vr;
  (void)value;
  if (n == 0) return fmi2OK;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2SetInteger: the FMU has no Integer variables");
  return fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
  INST(c);
  (void)vr;
  (void)value;
  if (n == 0) return fmi2OK;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2SetBoolean: the FMU has no settable Boolean variables");
  return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
  INST(c);
  (void)vr;
  (void)value;
  if (n == 0) return fmi2OK;
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2SetString: the FMU has no String variables");
  return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
  void *s;
  INST(c);
  if (!state) return fmi2Error;
  s = dlf_state_get(F, *state);
  if (!s) return fmi2Error;
  *state = s;
  return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
  INST(c);
  return (fmi2Status)dlf_state_set(F, state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
  INST(c);
  if (!state) return fmi2Error;
  if (dlf_state_free(F, *state)) return fmi2Error;
  *state = NULL;
  return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
  INST(c);
  (void)state;
  if (!size) return fmi2Error;
  *size = dlf_serialized_size();
  return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
  INST(c);
  return (fmi2Status)dlf_serialize(F, state, (unsigned char *)bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
  INST(c);
  return (fmi2Status)dlf_deserialize_into(F, (const unsigned char *)bytes, size, (void **)state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  INST(c);
  return (fmi2Status)dlf_directional(F, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}

/* ---- Model Exchange ---- */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
  INST(c);
  if (F->kind != DLF_ME || dlf_mode_check(F, "fmi2EnterEventMode", DLF_M(DLF_EVENT) | DLF_M(DLF_CONT))) return fmi2Error;
  F->d.mode = DLF_EVENT;
  return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
  INST(c);
  if (!info || F->kind != DLF_ME || dlf_mode_check(F, "fmi2NewDiscreteStates", DLF_M(DLF_EVENT))) return fmi2Error;
  info->newDiscreteStatesNeeded = fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = fmi2False;
  info->nextEventTimeDefined = fmi2False;
  info->nextEventTime = 0.0;
  return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
  INST(c);
  if (F->kind != DLF_ME || dlf_mode_check(F, "fmi2EnterContinuousTimeMode", DLF_M(DLF_EVENT))) return fmi2Error;
  F->d.mode = DLF_CONT;
  return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
  INST(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!enterEventMode || !terminateSimulation) return fmi2Error;
  if (F->kind != DLF_ME || dlf_mode_check(F, "fmi2CompletedIntegratorStep", DLF_M(DLF_CONT))) return fmi2Error;
  *enterEventMode = fmi2False;
  *terminateSimulation = fmi2False;
  return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
  INST(c);
  return (fmi2Status)dlf_set_time(F, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
  INST(c);
  return (fmi2Status)dlf_set_states(F, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
  INST(c);
  return (fmi2Status)dlf_get_derivatives(F, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
  INST(c);
  (void)eventIndicators;
  if (ni != 0) {
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2GetEventIndicators: the FMU has no event indicators");
    return fmi2Error;
  }
  return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
  INST(c);
  return (fmi2Status)dlf_get_states(F, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
  INST(c);
  return (fmi2Status)dlf_get_nominals(F, x_nominal, nx);
}

/* ---- Co-Simulation ---- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  INST(c);
  return (fmi2Status)dlf_set_input_derivatives(F, vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
  INST(c);
  return (fmi2Status)dlf_get_output_derivatives(F, vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  INST(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (F->kind != DLF_CS) {
    dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2DoStep: instantiated for Model Exchange");
    return fmi2Error;
  }
  return (fmi2Status)dlf_do_step(F, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
  INST(c);
  dlf_logf(F, DLF_ERROR, "logStatusError", "fmi2CancelStep: doStep is synchronous; nothing to cancel");
  return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
  INST(c);
  (void)s;
  if (!value) return fmi2Error;
  *value = fmi2OK;
  return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
  INST(c);
  if (!value) return fmi2Error;
  if (s == fmi2LastSuccessfulTime) {
    *value = dl_solver_time(&F->d.S);
    return fmi2OK;
  }
  return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
  INST(c);
  (void)s;
  (void)value;
  return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
  INST(c);
  if (!value) return fmi2Error;
  if (s == fmi2Terminated) {
    *value = fmi2False;
    return fmi2OK;
  }
  return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
  INST(c);
  (void)s;
  (void)value;
  return fmi2Discard;
}
