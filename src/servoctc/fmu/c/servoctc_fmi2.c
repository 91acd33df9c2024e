/* servoctc FMU: the FMI 2.0 co-simulation API around servoctc_fmu.c. Fixed text.
 *
 * Built against the standard's own headers (fmi2Functions.h, fmi2FunctionTypes.h,
 * fmi2TypesPlatform.h; servoctc takes the copies the fmpy package ships). One instance is
 * one sv_fmu2 allocated with the environment's allocateMemory; no globals, so any number
 * of instances may live in one process. Calls outside the sequence the standard allows
 * return fmi2Error with a logged message; a step that does not converge returns
 * fmi2Discard, logs why and leaves the instance as it was. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "servoctc_fmu.h"

typedef struct {
  sv_fmu_state s;
  sv_fmu_params m;
  fmi2CallbackFunctions cb;
  char name[256];
  int logging;
} sv_fmu2;

/* the logger's message is a format: the text is passed with each '%' doubled and no
 * arguments, so that a logger which does not format (a ctypes callback) reads it as is */
static void sv_emit(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                    const char *category, const char *text) {
  char esc[2048];
  size_t k = 0;
  for (const char *c = text; *c && k + 2 < sizeof esc; ++c) {
    if (*c == '%') esc[k++] = '%';
    esc[k++] = *c;
  }
  esc[k] = 0;
  cb->logger(cb->componentEnvironment, name, status, category, esc);
}

/* what servoctc_fmi_glue.h needs */
#define SV_STATUS fmi2Status
#define SV_OK fmi2OK
#define SV_DISCARD fmi2Discard
#define SV_ERROR fmi2Error
#define SV_HANDLE c
#define SV_SAVED_TAG 0x5e2f3a01UL
typedef sv_fmu2 sv_inst;

static void sv_emit_text(sv_inst *f, fmi2Status status, const char *category, const char *text) {
  if (f->cb.logger) sv_emit(&f->cb, f->name, status, category, text);
}
static void *sv_alloc(sv_inst *f, size_t size) { return f->cb.allocateMemory(1, size); }
static void sv_release(sv_inst *f, void *p) { f->cb.freeMemory(p); }

#include "servoctc_fmi_glue.h"

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)nCategories;
  (void)categories;
  if (!c) return fmi2Error;
  f->logging = loggingOn ? 1 : 0;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
  (void)fmuResourceLocation;
  (void)visible;
  if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
  const char *name = instanceName ? instanceName : "?";
  if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, SV_FMU_GUID) != 0) {
    if (functions->logger)
      sv_emit(functions, name, fmi2Error, "logStatusError",
              fmuType != fmi2CoSimulation
                  ? "fmi2Instantiate: this FMU is for co-simulation only"
                  : "fmi2Instantiate: the GUID is not this FMU's (" SV_FMU_GUID ")");
    return NULL;
  }
  sv_fmu2 *f = (sv_fmu2 *)functions->allocateMemory(1, sizeof(sv_fmu2));
  if (!f) return NULL;
  memset(f, 0, sizeof *f);
  f->cb = *functions;
  snprintf(f->name, sizeof f->name, "%s", name);
  f->logging = loggingOn ? 1 : 0;
  sv_fmu_start(&f->s);
  sv_fmu_setup(&f->m, &f->s);
  return f;
}

void fmi2FreeInstance(fmi2Component c) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  if (f) f->cb.freeMemory(f);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)toleranceDefined;
  (void)tolerance;
  (void)stopTimeDefined;
  (void)stopTime;
  SV_CHECK("fmi2SetupExperiment", SV_M_(SV_FMU_INSTANTIATED));
#ifndef SV_FMU_PLANT
  if (startTime != 0.0)
    return sv_fail(f, "fmi2SetupExperiment", "the controller starts at t = 0 (its desired "
                   "start z_0 and the reference p(t) are the scenario's); startTime must be 0");
#endif
  f->s.t = startTime;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2EnterInitializationMode", SV_M_(SV_FMU_INSTANTIATED));
  f->s.mode = SV_FMU_INITIALIZATION;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2ExitInitializationMode", SV_M_(SV_FMU_INITIALIZATION));
  sv_fmu_setup(&f->m, &f->s);
  f->s.mode = SV_FMU_STEPPING;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2Terminate", SV_M_(SV_FMU_STEPPING) | SV_M_(SV_FMU_INITIALIZATION));
  f->s.mode = SV_FMU_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  if (!c) return fmi2Error;
  sv_fmu_start(&f->s);
  sv_fmu_setup(&f->m, &f->s);
  return fmi2OK;
}

/* ---- getting and setting values ----------------------------------------------------- */

/* vr is an Integer variable's (a plant FMU has none) */
static int sv_is_int(fmi2ValueReference vr) {
#if SV_FMU_NINT > 0
  return vr < SV_FMU_NINT;
#else
  (void)vr;
  return 0;
#endif
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2GetReal", SV_ANY_BUT_FAILED);
  for (size_t k = 0; k < nvr; ++k) {
    if (vr[k] >= SV_FMU_NREAL) return sv_fail(f, "fmi2GetReal", "unknown value reference");
    value[k] = f->s.r[vr[k]];
  }
  return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2GetInteger", SV_ANY_BUT_FAILED);
  for (size_t k = 0; k < nvr; ++k) {
    if (!sv_is_int(vr[k])) return sv_fail(f, "fmi2GetInteger", "unknown value reference");
    value[k] = f->s.i[vr[k]];
  }
  return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)vr;
  (void)value;
  SV_CHECK("fmi2GetBoolean", SV_ANY_BUT_FAILED);
  return nvr ? sv_fail(f, "fmi2GetBoolean", "this FMU has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)vr;
  (void)value;
  SV_CHECK("fmi2GetString", SV_ANY_BUT_FAILED);
  return nvr ? sv_fail(f, "fmi2GetString", "this FMU has no String variables") : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  char msg[512];
  SV_CHECK("fmi2SetReal", SV_M_(SV_FMU_INSTANTIATED) | SV_M_(SV_FMU_INITIALIZATION) |
                              SV_M_(SV_FMU_STEPPING));
  for (size_t k = 0; k < nvr; ++k)
    if (sv_fmu_set_real(&f->s, vr[k], value[k], msg, sizeof msg))
      return sv_fail(f, "fmi2SetReal", msg);
  return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)value;
  SV_CHECK("fmi2SetInteger", SV_ANY_BUT_FAILED);
  for (size_t k = 0; k < nvr; ++k)
    if (sv_is_int(vr[k]))
      return sv_fail(f, "fmi2SetInteger", "newton_iters and status are outputs");
  return nvr ? sv_fail(f, "fmi2SetInteger", "unknown value reference") : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)vr;
  (void)value;
  SV_CHECK("fmi2SetBoolean", SV_ANY_BUT_FAILED);
  return nvr ? sv_fail(f, "fmi2SetBoolean", "this FMU has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)vr;
  (void)value;
  SV_CHECK("fmi2SetString", SV_ANY_BUT_FAILED);
  return nvr ? sv_fail(f, "fmi2SetString", "this FMU has no String variables") : fmi2OK;
}

/* ---- the FMU state -------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2GetFMUstate", SV_ANY_BUT_FAILED);
  return sv_state_get(f, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2SetFMUstate", SV_ANY_BUT_FAILED);
  return sv_state_set(f, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
  if (!c) return fmi2Error;
  sv_state_free((sv_fmu2 *)c, FMUstate);
  return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
  (void)FMUstate;
  if (!c) return fmi2Error;
  *size = SV_SERIALIZED_SIZE;
  return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2SerializeFMUstate", SV_ANY_BUT_FAILED);
  return sv_state_serialize(f, "fmi2SerializeFMUstate", FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  SV_CHECK("fmi2DeSerializeFMUstate", SV_ANY_BUT_FAILED);
  return sv_state_deserialize(f, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
  (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown;
  (void)dvUnknown;
  return sv_fail((sv_fmu2 *)c, "fmi2GetDirectionalDerivative", "not provided by this FMU");
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
  (void)vr, (void)nvr, (void)order, (void)value;
  return sv_fail((sv_fmu2 *)c, "fmi2SetRealInputDerivatives", "inputs are held, not "
                 "interpolated (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
  (void)vr, (void)nvr, (void)order, (void)value;
  return sv_fail((sv_fmu2 *)c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  (void)noSetFMUStatePriorToCurrentPoint;
  SV_CHECK("fmi2DoStep", SV_M_(SV_FMU_STEPPING));
  return sv_do_step(f, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
  return sv_fail((sv_fmu2 *)c, "fmi2CancelStep", "fmi2DoStep never runs asynchronously");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
  (void)s, (void)value;
  return sv_fail((sv_fmu2 *)c, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  if (!c) return fmi2Error;
  if (s == fmi2LastSuccessfulTime) {
    *value = f->s.t;
    return fmi2OK;
  }
  return sv_fail(f, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is provided");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
  (void)s, (void)value;
  return sv_fail((sv_fmu2 *)c, "fmi2GetIntegerStatus", "not provided by this FMU");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
  sv_fmu2 *f = (sv_fmu2 *)c;
  if (!c) return fmi2Error;
  if (s == fmi2Terminated) {
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
  }
  return sv_fail(f, "fmi2GetBooleanStatus", "only fmi2Terminated is provided");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
  (void)s, (void)value;
  return sv_fail((sv_fmu2 *)c, "fmi2GetStringStatus", "not provided by this FMU");
}
