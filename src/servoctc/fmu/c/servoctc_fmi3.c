/* servoctc FMU: the FMI 3.0 co-simulation API around servoctc_fmu.c. Fixed text.
 *
 * Built against the standard's own headers (fmi3Functions.h, fmi3FunctionTypes.h,
 * fmi3PlatformTypes.h; servoctc takes the copies the fmpy package ships). Value
 * references: the Float64 variables 0 .. SV_FMU_NREAL - 1 (the state's r), the Int32
 * variables after them (i), then the independent variable time. Co-simulation without
 * event mode, clocks or intermediate updates; the other interface types' functions are
 * there and return fmi3Error. One instance is one malloc'd sv_fmu3; no globals. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "servoctc_fmu.h"

#define SV_VR_INT0 SV_FMU_NREAL                   /* the first Int32 variable */
#define SV_VR_TIME (SV_FMU_NREAL + SV_FMU_NINT)  /* the independent variable */

typedef struct {
  sv_fmu_state s;
  sv_fmu_params m;
  fmi3InstanceEnvironment env;
  fmi3LogMessageCallback log;
  char name[256];
  int logging;
} sv_fmu3;

/* what servoctc_fmi_glue.h needs */
#define SV_STATUS fmi3Status
#define SV_OK fmi3OK
#define SV_DISCARD fmi3Discard
#define SV_ERROR fmi3Error
#define SV_HANDLE instance
#define SV_SAVED_TAG 0x5e3f3a01UL
typedef sv_fmu3 sv_inst;

/* the message is plain text in FMI 3.0 (not a format) */
static void sv_emit_text(sv_inst *f, fmi3Status status, const char *category, const char *text) {
  if (f->log) f->log(f->env, status, category, text);
}
static void *sv_alloc(sv_inst *f, size_t size) {
  (void)f;
  return calloc(1, size);
}
static void sv_release(sv_inst *f, void *p) {
  (void)f;
  free(p);
}

#include "servoctc_fmi_glue.h"

#define SV_SELF sv_fmu3 *f = (sv_fmu3 *)instance

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
  SV_SELF;
  (void)nCategories;
  (void)categories;
  if (!instance) return fmi3Error;
  f->logging = loggingOn ? 1 : 0;
  return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
  (void)resourcePath, (void)visible, (void)earlyReturnAllowed;
  (void)requiredIntermediateVariables, (void)intermediateUpdate;
  const char *why = NULL;
  if (!instantiationToken || strcmp(instantiationToken, SV_FMU_GUID) != 0)
    why = "fmi3InstantiateCoSimulation: the instantiation token is not this FMU's ("
          SV_FMU_GUID ")";
  else if (eventModeUsed)
    why = "fmi3InstantiateCoSimulation: this FMU has no event mode (hasEventMode is false)";
  else if (nRequiredIntermediateVariables)
    why = "fmi3InstantiateCoSimulation: this FMU provides no intermediate updates";
  if (why) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", why);
    return NULL;
  }
  sv_fmu3 *f = (sv_fmu3 *)calloc(1, sizeof(sv_fmu3));
  if (!f) return NULL;
  f->env = instanceEnvironment;
  f->log = logMessage;
  snprintf(f->name, sizeof f->name, "%s", instanceName ? instanceName : "?");
  f->logging = loggingOn ? 1 : 0;
  sv_fmu_start(&f->s);
  sv_fmu_setup(&f->m, &f->s);
  return f;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
  (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
  (void)loggingOn;
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateModelExchange: this FMU is for co-simulation only");
  return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
  (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
  (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateScheduledExecution: this FMU is for co-simulation only");
  return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  SV_SELF;
  (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
  SV_CHECK("fmi3EnterInitializationMode", SV_M_(SV_FMU_INSTANTIATED));
#ifndef SV_FMU_PLANT
  if (startTime != 0.0)
    return sv_fail(f, "fmi3EnterInitializationMode", "the controller starts at t = 0 (its "
                   "desired start z_0 and the reference p(t) are the scenario's); startTime "
                   "must be 0");
#endif
  f->s.t = startTime;
  f->s.mode = SV_FMU_INITIALIZATION;
  return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  SV_SELF;
  SV_CHECK("fmi3ExitInitializationMode", SV_M_(SV_FMU_INITIALIZATION));
  sv_fmu_setup(&f->m, &f->s);
  f->s.mode = SV_FMU_STEPPING;
  return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
  SV_SELF;
  SV_CHECK("fmi3Terminate", SV_M_(SV_FMU_STEPPING) | SV_M_(SV_FMU_INITIALIZATION));
  f->s.mode = SV_FMU_TERMINATED;
  return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
  SV_SELF;
  if (!instance) return fmi3Error;
  sv_fmu_start(&f->s);
  sv_fmu_setup(&f->m, &f->s);
  return fmi3OK;
}

/* ---- getting and setting values ----------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
  SV_SELF;
  SV_CHECK("fmi3GetFloat64", SV_ANY_BUT_FAILED);
  if (nValues != nValueReferences)
    return sv_fail(f, "fmi3GetFloat64", "one value per value reference (no arrays)");
  for (size_t k = 0; k < nValueReferences; ++k) {
    fmi3ValueReference vr = valueReferences[k];
    if (vr == SV_VR_TIME) values[k] = f->s.t;
    else if (vr < SV_FMU_NREAL) values[k] = f->s.r[vr];
    else return sv_fail(f, "fmi3GetFloat64", "not the value reference of a Float64 variable");
  }
  return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
  SV_SELF;
  char msg[512];
  SV_CHECK("fmi3SetFloat64", SV_M_(SV_FMU_INSTANTIATED) | SV_M_(SV_FMU_INITIALIZATION) |
                                 SV_M_(SV_FMU_STEPPING));
  if (nValues != nValueReferences)
    return sv_fail(f, "fmi3SetFloat64", "one value per value reference (no arrays)");
  for (size_t k = 0; k < nValueReferences; ++k) {
    if (valueReferences[k] == SV_VR_TIME)
      return sv_fail(f, "fmi3SetFloat64", "time is the independent variable");
    if (sv_fmu_set_real(&f->s, valueReferences[k], values[k], msg, sizeof msg))
      return sv_fail(f, "fmi3SetFloat64", msg);
  }
  return fmi3OK;
}

/* vr is an Int32 variable's (a plant FMU has none) */
static int sv_is_int(fmi3ValueReference vr) {
#if SV_FMU_NINT > 0
  return vr >= SV_VR_INT0 && vr < SV_VR_INT0 + SV_FMU_NINT;
#else
  (void)vr;
  return 0;
#endif
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
  SV_SELF;
  SV_CHECK("fmi3GetInt32", SV_ANY_BUT_FAILED);
  if (nValues != nValueReferences)
    return sv_fail(f, "fmi3GetInt32", "one value per value reference (no arrays)");
  for (size_t k = 0; k < nValueReferences; ++k) {
    if (!sv_is_int(valueReferences[k]))
      return sv_fail(f, "fmi3GetInt32", "not the value reference of an Int32 variable");
    values[k] = f->s.i[valueReferences[k] - SV_VR_INT0];
  }
  return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
  SV_SELF;
  (void)valueReferences, (void)values, (void)nValues;
  SV_CHECK("fmi3SetInt32", SV_ANY_BUT_FAILED);
  return nValueReferences ? sv_fail(f, "fmi3SetInt32", "newton_iters and status are outputs")
                          : fmi3OK;
}

/* the variable types this FMU does not have: any value reference is an error */
#define SV_NO_TYPE(Fn, T, CONST)                                                              \
  fmi3Status Fn(fmi3Instance instance, const fmi3ValueReference valueReferences[],            \
                size_t nValueReferences, CONST T values[], size_t nValues) {                  \
    SV_SELF;                                                                                  \
    (void)valueReferences, (void)values, (void)nValues;                                       \
    SV_CHECK(#Fn, SV_ANY_BUT_FAILED);                                                         \
    return nValueReferences ? sv_fail(f, #Fn, "this FMU has no variables of this type")      \
                            : fmi3OK;                                                         \
  }
#define SV_NOTHING
SV_NO_TYPE(fmi3GetFloat32, fmi3Float32, SV_NOTHING)
SV_NO_TYPE(fmi3GetInt8, fmi3Int8, SV_NOTHING)
SV_NO_TYPE(fmi3GetUInt8, fmi3UInt8, SV_NOTHING)
SV_NO_TYPE(fmi3GetInt16, fmi3Int16, SV_NOTHING)
SV_NO_TYPE(fmi3GetUInt16, fmi3UInt16, SV_NOTHING)
SV_NO_TYPE(fmi3GetUInt32, fmi3UInt32, SV_NOTHING)
SV_NO_TYPE(fmi3GetInt64, fmi3Int64, SV_NOTHING)
SV_NO_TYPE(fmi3GetUInt64, fmi3UInt64, SV_NOTHING)
SV_NO_TYPE(fmi3GetBoolean, fmi3Boolean, SV_NOTHING)
SV_NO_TYPE(fmi3GetString, fmi3String, SV_NOTHING)
SV_NO_TYPE(fmi3SetFloat32, fmi3Float32, const)
SV_NO_TYPE(fmi3SetInt8, fmi3Int8, const)
SV_NO_TYPE(fmi3SetUInt8, fmi3UInt8, const)
SV_NO_TYPE(fmi3SetInt16, fmi3Int16, const)
SV_NO_TYPE(fmi3SetUInt16, fmi3UInt16, const)
SV_NO_TYPE(fmi3SetUInt32, fmi3UInt32, const)
SV_NO_TYPE(fmi3SetInt64, fmi3Int64, const)
SV_NO_TYPE(fmi3SetUInt64, fmi3UInt64, const)
SV_NO_TYPE(fmi3SetBoolean, fmi3Boolean, const)
SV_NO_TYPE(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
  (void)valueReferences, (void)nValueReferences, (void)valueSizes, (void)values, (void)nValues;
  return sv_fail((sv_fmu3 *)instance, "fmi3GetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
  (void)valueReferences, (void)nValueReferences, (void)valueSizes, (void)values, (void)nValues;
  return sv_fail((sv_fmu3 *)instance, "fmi3SetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
  (void)valueReferences, (void)nValueReferences, (void)values;
  return sv_fail((sv_fmu3 *)instance, "fmi3GetClock", "this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
  (void)valueReferences, (void)nValueReferences, (void)values;
  return sv_fail((sv_fmu3 *)instance, "fmi3SetClock", "this FMU has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
  (void)valueReference, (void)nDependencies;
  return sv_fail((sv_fmu3 *)instance, "fmi3GetNumberOfVariableDependencies",
                 "not provided (providesPerElementDependencies is false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
  (void)dependent, (void)elementIndicesOfDependent, (void)independents;
  (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
  return sv_fail((sv_fmu3 *)instance, "fmi3GetVariableDependencies",
                 "not provided (providesPerElementDependencies is false)");
}

/* ---- the FMU state -------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
  SV_SELF;
  SV_CHECK("fmi3GetFMUState", SV_ANY_BUT_FAILED);
  return sv_state_get(f, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
  SV_SELF;
  SV_CHECK("fmi3SetFMUState", SV_ANY_BUT_FAILED);
  return sv_state_set(f, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
  if (!instance) return fmi3Error;
  sv_state_free((sv_fmu3 *)instance, FMUState);
  return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
  (void)FMUState;
  if (!instance) return fmi3Error;
  *size = SV_SERIALIZED_SIZE;
  return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
  SV_SELF;
  SV_CHECK("fmi3SerializeFMUState", SV_ANY_BUT_FAILED);
  return sv_state_serialize(f, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
  SV_SELF;
  SV_CHECK("fmi3DeserializeFMUState", SV_ANY_BUT_FAILED);
  return sv_state_deserialize(f, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---- what this FMU does not provide ---------------------------------------------------- */

#define SV_NOT_PROVIDED(Fn, why)                                                              \
  do {                                                                                        \
    return sv_fail((sv_fmu3 *)instance, #Fn, why);                                            \
  } while (0)

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
  (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
  (void)sensitivity, (void)nSensitivity;
  SV_NOT_PROVIDED(fmi3GetDirectionalDerivative, "not provided by this FMU");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
  (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
  (void)sensitivity, (void)nSensitivity;
  SV_NOT_PROVIDED(fmi3GetAdjointDerivative, "not provided by this FMU");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
  SV_NOT_PROVIDED(fmi3EnterConfigurationMode, "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
  SV_NOT_PROVIDED(fmi3ExitConfigurationMode, "this FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
                                  const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
  (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
  SV_NOT_PROVIDED(fmi3GetIntervalDecimal, "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
  (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  (void)qualifiers;
  SV_NOT_PROVIDED(fmi3GetIntervalFraction, "this FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
  (void)valueReferences, (void)nValueReferences, (void)shifts;
  SV_NOT_PROVIDED(fmi3GetShiftDecimal, "this FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
  (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  SV_NOT_PROVIDED(fmi3GetShiftFraction, "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
                                  const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
  (void)valueReferences, (void)nValueReferences, (void)intervals;
  SV_NOT_PROVIDED(fmi3SetIntervalDecimal, "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
  (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  SV_NOT_PROVIDED(fmi3SetIntervalFraction, "this FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
  (void)valueReferences, (void)nValueReferences, (void)shifts;
  SV_NOT_PROVIDED(fmi3SetShiftDecimal, "this FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
  (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  SV_NOT_PROVIDED(fmi3SetShiftFraction, "this FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
  SV_NOT_PROVIDED(fmi3EvaluateDiscreteStates, "this FMU has no event mode");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
  (void)discreteStatesNeedUpdate, (void)terminateSimulation;
  (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged;
  (void)nextEventTimeDefined, (void)nextEventTime;
  SV_NOT_PROVIDED(fmi3UpdateDiscreteStates, "this FMU has no event mode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
  SV_NOT_PROVIDED(fmi3EnterEventMode, "this FMU has no event mode");
}

/* model exchange and scheduled execution: not this FMU's interface types */
#define SV_NOT_ME(Fn) SV_NOT_PROVIDED(Fn, "this FMU is for co-simulation only")

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
  SV_NOT_ME(fmi3EnterContinuousTimeMode);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
  (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
  SV_NOT_ME(fmi3CompletedIntegratorStep);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
  (void)time;
  SV_NOT_ME(fmi3SetTime);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
  (void)continuousStates, (void)nContinuousStates;
  SV_NOT_ME(fmi3SetContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
  (void)derivatives, (void)nContinuousStates;
  SV_NOT_ME(fmi3GetContinuousStateDerivatives);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
  (void)eventIndicators, (void)nEventIndicators;
  SV_NOT_ME(fmi3GetEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
  (void)continuousStates, (void)nContinuousStates;
  SV_NOT_ME(fmi3GetContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
  (void)nominals, (void)nContinuousStates;
  SV_NOT_ME(fmi3GetNominalsOfContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
  if (!instance) return fmi3Error;
  *nEventIndicators = 0;
  return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
  if (!instance) return fmi3Error;
  *nContinuousStates = 0;
  return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
  (void)clockReference, (void)activationTime;
  SV_NOT_PROVIDED(fmi3ActivateModelPartition, "this FMU is for co-simulation only");
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
  SV_SELF;
  SV_CHECK("fmi3EnterStepMode", SV_M_(SV_FMU_STEPPING));
  return fmi3OK; /* without event mode the instance is in step mode after initialisation */
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
  (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
  SV_NOT_PROVIDED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
  SV_SELF;
  (void)noSetFMUStatePriorToCurrentPoint;
  SV_CHECK("fmi3DoStep", SV_M_(SV_FMU_STEPPING));
  fmi3Status st = sv_do_step(f, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
  if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
  if (terminateSimulation) *terminateSimulation = fmi3False;
  if (earlyReturn) *earlyReturn = fmi3False;
  if (lastSuccessfulTime) *lastSuccessfulTime = f->s.t;
  return st;
}
