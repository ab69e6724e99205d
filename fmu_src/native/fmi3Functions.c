/* fmi3Functions.c: the FMI 3.0 API (co-simulation and model exchange) over instance.c.
 * Every function only converts FMI 3 types and names the call; the checks are in instance.c.
 * Scalar variables only: nValues must equal nValueReferences. No clocks, no scheduled
 * execution, no event mode in co-simulation (hasEventMode is false). */
#include <stdint.h>
#include <stdlib.h>

#include "fmi3Functions.h"
#include "instance.h"

#define COMP ((ModelInstance *)instance)

/* ---- the FMI 3.0 state table: where each function may be called -------------------------------
 * FMI 3.0, section 2.3 (the common states) and the model-exchange and co-simulation chapters,
 * for this FMU: no clocks, no configuration mode, co-simulation without event mode and
 * intermediate update, so Configuration, Reconfiguration, Clock Activation, Intermediate
 * Update and Step Discarded never occur and are absent. Where the standard leaves a call to
 * the FMU's capabilities (clocks, interval and shift functions of an FMU without clocks) the
 * mask is the narrow one. FOR_CS / FOR_ME: the interface types a function exists for.
 * docs/native_fmu.md shows this table (tests/test_native_hardening.py compares them). */
#define INST StateInstantiated
#define INIT StateInitializationMode
#define EVENT StateEventMode
#define CONT StateContinuousTimeMode
#define STEP StateStepComplete
#define TERM StateTerminated
#define ALL (INST | INIT | EVENT | CONT | STEP | TERM)
#define GETTERS (INIT | EVENT | CONT | STEP | TERM)

#define MASK_fmi3SetDebugLogging ALL
#define MASK_fmi3EnterInitializationMode INST
#define MASK_fmi3ExitInitializationMode INIT
#define MASK_fmi3EnterEventMode (FOR_ME | CONT)
#define MASK_fmi3Terminate (EVENT | CONT | STEP)
#define MASK_fmi3Reset ALL
#define MASK_fmi3GetFloat32 GETTERS
#define MASK_fmi3GetFloat64 GETTERS
#define MASK_fmi3GetInt8 GETTERS
#define MASK_fmi3GetUInt8 GETTERS
#define MASK_fmi3GetInt16 GETTERS
#define MASK_fmi3GetUInt16 GETTERS
#define MASK_fmi3GetInt32 GETTERS
#define MASK_fmi3GetUInt32 GETTERS
#define MASK_fmi3GetInt64 GETTERS
#define MASK_fmi3GetUInt64 GETTERS
#define MASK_fmi3GetBoolean GETTERS
#define MASK_fmi3GetString GETTERS
#define MASK_fmi3GetBinary GETTERS
#define MASK_fmi3SetFloat32 (INST | INIT | EVENT | CONT | STEP)
#define MASK_fmi3SetFloat64 (INST | INIT | EVENT | CONT | STEP)
/* discrete-time types: not in continuous-time mode */
#define MASK_fmi3SetInt8 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetUInt8 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetInt16 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetUInt16 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetInt32 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetUInt32 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetInt64 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetUInt64 (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetBoolean (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetString (INST | INIT | EVENT | STEP)
#define MASK_fmi3SetBinary (INST | INIT | EVENT | STEP)
#define MASK_fmi3GetClock EVENT
#define MASK_fmi3SetClock EVENT
#define MASK_fmi3GetNumberOfVariableDependencies (INST | GETTERS)
#define MASK_fmi3GetVariableDependencies (INST | GETTERS)
#define MASK_fmi3GetFMUState ALL
#define MASK_fmi3SetFMUState ALL
#define MASK_fmi3FreeFMUState ALL
#define MASK_fmi3SerializedFMUStateSize ALL
#define MASK_fmi3SerializeFMUState ALL
#define MASK_fmi3DeserializeFMUState ALL
#define MASK_fmi3GetDirectionalDerivative (INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi3GetAdjointDerivative (INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi3EnterConfigurationMode (INST | EVENT | STEP)
#define MASK_fmi3ExitConfigurationMode 0   /* configuration modes: never entered */
#define MASK_fmi3GetIntervalDecimal (INIT | EVENT)
#define MASK_fmi3GetIntervalFraction (INIT | EVENT)
#define MASK_fmi3GetShiftDecimal (INIT | EVENT)
#define MASK_fmi3GetShiftFraction (INIT | EVENT)
#define MASK_fmi3SetIntervalDecimal (INIT | EVENT)
#define MASK_fmi3SetIntervalFraction (INIT | EVENT)
#define MASK_fmi3SetShiftDecimal (INIT | EVENT)
#define MASK_fmi3SetShiftFraction (INIT | EVENT)
#define MASK_fmi3EvaluateDiscreteStates (FOR_ME | EVENT)
#define MASK_fmi3UpdateDiscreteStates (FOR_ME | EVENT)
/* model exchange */
#define MASK_fmi3EnterContinuousTimeMode (FOR_ME | EVENT)
#define MASK_fmi3CompletedIntegratorStep (FOR_ME | CONT)
#define MASK_fmi3SetTime (FOR_ME | CONT)   /* section 3.2.1; event mode (2.3.5) lists it not */
#define MASK_fmi3SetContinuousStates (FOR_ME | CONT)
#define MASK_fmi3GetContinuousStateDerivatives (FOR_ME | INIT | EVENT | CONT | TERM)
#define MASK_fmi3GetEventIndicators (FOR_ME | INIT | EVENT | CONT | TERM)
#define MASK_fmi3GetContinuousStates (FOR_ME | INIT | EVENT | CONT | TERM)
/* sections 2.3.3 (initialization mode), 2.3.4 (initialized: event and continuous-time mode),
 * 2.3.8 (terminated) */
#define MASK_fmi3GetNominalsOfContinuousStates (FOR_ME | INIT | EVENT | CONT | TERM)
/* listed in sections 2.3.2 (instantiated) and 2.3.5 (event mode) only */
#define MASK_fmi3GetNumberOfEventIndicators (FOR_ME | INST | EVENT)
#define MASK_fmi3GetNumberOfContinuousStates (FOR_ME | INST | EVENT)
/* co-simulation */
#define MASK_fmi3EnterStepMode (FOR_CS)   /* from event mode, which this FMU has not */
#define MASK_fmi3GetOutputDerivatives (FOR_CS | STEP | TERM)
#define MASK_fmi3DoStep (FOR_CS | STEP)
#define MASK_fmi3ActivateModelPartition 0   /* scheduled execution: not provided */

/* refuse a call outside its states, with the reason logged */
#define CHECK(name)                                                                        \
    do {                                                                                   \
        Status check_ = inst_check(COMP, #name, MASK_##name);                              \
        if (check_ != OK) return (fmi3Status)check_;                                       \
    } while (0)

static void log_sink(ModelInstance *comp, Status status, const char *category, const char *msg) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)comp->logger;
    logger((fmi3InstanceEnvironment)comp->environment, (fmi3Status)status, category, msg);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK(fmi3SetDebugLogging);
    return (fmi3Status)inst_set_debug_logging(COMP, "fmi3SetDebugLogging", loggingOn, nCategories,
                                              categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logger) {
    (void)visible;
    ModelInstance *comp = inst_create("fmi3InstantiateModelExchange", instanceName, ModelExchange,
                                      instantiationToken, 3, logger ? log_sink : NULL,
                                      (void *)logger, instanceEnvironment, loggingOn);
    inst_set_resources(comp, resourcePath);
    return comp;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logger,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible;
    (void)earlyReturnAllowed;   /* the FMU never returns early: the flag may be ignored */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    ModelInstance *comp = inst_create("fmi3InstantiateCoSimulation", instanceName, CoSimulation,
                                      instantiationToken, 3, logger ? log_sink : NULL,
                                      (void *)logger, instanceEnvironment, loggingOn);
    inst_set_resources(comp, resourcePath);
    if (comp && eventModeUsed) {   /* hasEventMode is false in the modelDescription */
        logMessage(comp, Error, LOG_STATUS_ERROR,
                   "fmi3InstantiateCoSimulation: eventModeUsed is not supported "
                   "(hasEventMode is false)");
        inst_free(comp);
        return NULL;
    }
    return comp;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logger, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logger)
        logger(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: scheduled execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { inst_free(COMP); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    CHECK(fmi3EnterInitializationMode);
    (void)toleranceDefined; (void)tolerance;
    Status s = inst_setup_experiment(COMP, "fmi3EnterInitializationMode", startTime,
                                     stopTimeDefined, stopTime);
    if (s != OK) return (fmi3Status)s;
    return (fmi3Status)inst_enter_initialization(COMP, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK(fmi3ExitInitializationMode);
    return (fmi3Status)inst_exit_initialization(COMP, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    CHECK(fmi3EnterEventMode);
    return (fmi3Status)inst_enter_event_mode(COMP, "fmi3EnterEventMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK(fmi3Terminate);
    return (fmi3Status)inst_terminate(COMP, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK(fmi3Reset); return (fmi3Status)inst_reset(COMP, "fmi3Reset"); }

/* ---- values ---- */

static Status counts(ModelInstance *comp, const char *fn, size_t nvr, size_t nValues) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    if (nvr != nValues) {
        logMessage(comp, Error, LOG_STATUS_ERROR, "%s: %zu values for %zu value references (all "
                   "variables of this FMU are scalars)", fn, nValues, nvr);
        return Error;
    }
    return OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    /* the state check is inst_*'s, with MASK_fmi3GetFloat64 */
    Status s = counts(COMP, "fmi3GetFloat64", nvr, nValues);
    if (s != OK) return (fmi3Status)s;
    return (fmi3Status)inst_get_reals(COMP, "fmi3GetFloat64", MASK_fmi3GetFloat64, vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    /* the state check is inst_*'s, with MASK_fmi3SetFloat64 */
    Status s = counts(COMP, "fmi3SetFloat64", nvr, nValues);
    if (s != OK) return (fmi3Status)s;
    return (fmi3Status)inst_set_reals(COMP, "fmi3SetFloat64", MASK_fmi3SetFloat64, vr, nvr, values);
}

#define GET_CONVERTED(fn, TYPE, ctype, convert)                                            \
    Status s = counts(COMP, fn, nvr, nValues);                                             \
    if (s == OK) s = inst_check_arrays(COMP, fn, AFTER_INSTANTIATION, nvr, vr, values);   \
    for (size_t i = 0; s == OK && i < nvr; i++) {                                          \
        double v;                                                                          \
        s = inst_get_one(COMP, fn, TYPE, vr[i], &v);                                       \
        if (s == OK) values[i] = (ctype)(convert);                                         \
    }                                                                                      \
    return (fmi3Status)inst_evaluated(COMP, fn, nvr, s);

#define SET_CONVERTED(fn, TYPE, convert)                                                   \
    Status s = counts(COMP, fn, nvr, nValues);                                             \
    if (s == OK)                                                                           \
        s = inst_check_arrays(COMP, fn, StateInstantiated | StateInitializationMode |      \
                              StateEventMode | StateContinuousTimeMode | StateStepComplete, \
                              nvr, vr, values);                                            \
    for (size_t i = 0; s == OK && i < nvr; i++) s = inst_can_set(COMP, fn, TYPE, vr[i], convert); \
    for (size_t i = 0; s == OK && i < nvr; i++) s = inst_set_one(COMP, fn, TYPE, vr[i], convert); \
    return (fmi3Status)s;

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    CHECK(fmi3GetBoolean);
    GET_CONVERTED("fmi3GetBoolean", TYPE_BOOLEAN, fmi3Boolean, v != 0.0)
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    CHECK(fmi3SetBoolean);
    SET_CONVERTED("fmi3SetBoolean", TYPE_BOOLEAN, values[i] ? 1.0 : 0.0)
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    CHECK(fmi3GetInt32);
    GET_CONVERTED("fmi3GetInt32", TYPE_INTEGER, fmi3Int32, v)
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    CHECK(fmi3SetInt32);
    SET_CONVERTED("fmi3SetInt32", TYPE_INTEGER, (double)values[i])
}

/* the types this FMU has no variables of */
#define NO_SUCH_TYPE(name, ctype, qual)                                                    \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,      \
                    qual ctype values[], size_t nValues) {                                 \
        (void)vr; (void)values; (void)nValues;                                             \
        CHECK(name);                                                                       \
        return (fmi3Status)inst_no_such_type(COMP, #name, nvr);                            \
    }

NO_SUCH_TYPE(fmi3GetFloat32, fmi3Float32, )
NO_SUCH_TYPE(fmi3GetInt8, fmi3Int8, )
NO_SUCH_TYPE(fmi3GetUInt8, fmi3UInt8, )
NO_SUCH_TYPE(fmi3GetInt16, fmi3Int16, )
NO_SUCH_TYPE(fmi3GetUInt16, fmi3UInt16, )
NO_SUCH_TYPE(fmi3GetUInt32, fmi3UInt32, )
NO_SUCH_TYPE(fmi3GetInt64, fmi3Int64, )
NO_SUCH_TYPE(fmi3GetUInt64, fmi3UInt64, )
NO_SUCH_TYPE(fmi3SetFloat32, fmi3Float32, const)
NO_SUCH_TYPE(fmi3SetInt8, fmi3Int8, const)
NO_SUCH_TYPE(fmi3SetUInt8, fmi3UInt8, const)
NO_SUCH_TYPE(fmi3SetInt16, fmi3Int16, const)
NO_SUCH_TYPE(fmi3SetUInt16, fmi3UInt16, const)
NO_SUCH_TYPE(fmi3SetUInt32, fmi3UInt32, const)
NO_SUCH_TYPE(fmi3SetInt64, fmi3Int64, const)
NO_SUCH_TYPE(fmi3SetUInt64, fmi3UInt64, const)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    CHECK(fmi3GetString);
    if (nValues != nvr)   /* Strings are scalars here: one value per reference */
        return (fmi3Status)inst_unsupported(COMP, "fmi3GetString", "arrays (nValues != nvr)");
    return (fmi3Status)inst_get_strings(COMP, "fmi3GetString", vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    CHECK(fmi3SetString);
    if (nValues != nvr)
        return (fmi3Status)inst_unsupported(COMP, "fmi3SetString", "arrays (nValues != nvr)");
    return (fmi3Status)inst_set_strings(COMP, "fmi3SetString", vr, nvr, values);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    CHECK(fmi3GetBinary);
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3GetBinary", nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    CHECK(fmi3SetBinary);
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3SetBinary", nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    CHECK(fmi3GetClock);
    (void)vr; (void)values;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3GetClock", nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    CHECK(fmi3SetClock);
    (void)vr; (void)values;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3SetClock", nvr);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                               size_t *nDependencies) {
    CHECK(fmi3GetNumberOfVariableDependencies);
    (void)vr; (void)nDependencies;
    return (fmi3Status)inst_unsupported(COMP, "fmi3GetNumberOfVariableDependencies",
                                        "the dependencies are in the modelDescription");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    CHECK(fmi3GetVariableDependencies);
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return (fmi3Status)inst_unsupported(COMP, "fmi3GetVariableDependencies",
                                        "the dependencies are in the modelDescription");
}

/* ---- FMU state ---- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3GetFMUState);
    return (fmi3Status)inst_get_state(COMP, "fmi3GetFMUState", (void **)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK(fmi3SetFMUState);
    return (fmi3Status)inst_set_state(COMP, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3FreeFMUState);
    return (fmi3Status)inst_free_state(COMP, "fmi3FreeFMUState", (void **)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    CHECK(fmi3SerializedFMUStateSize);
    return (fmi3Status)inst_serialized_size(COMP, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK(fmi3SerializeFMUState);
    return (fmi3Status)inst_serialize(COMP, "fmi3SerializeFMUState", FMUState, serializedState,
                                      size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK(fmi3DeserializeFMUState);
    return (fmi3Status)inst_deserialize(COMP, "fmi3DeserializeFMUState", serializedState, size,
                                        (void **)FMUState);
}

/* ---- derivatives ---- */

static Status seeds(ModelInstance *comp, const char *fn, size_t nSeed, size_t expectSeed,
                    size_t nSens, size_t expectSens) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    if (nSeed != expectSeed || nSens != expectSens) {
        logMessage(comp, Error, LOG_STATUS_ERROR, "%s: nSeed %zu and nSensitivity %zu, expected "
                   "%zu and %zu (scalar variables)", fn, nSeed, nSens, expectSeed, expectSens);
        return Error;
    }
    return OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    CHECK(fmi3GetDirectionalDerivative);
    const char *fn = "fmi3GetDirectionalDerivative";
    Status s = seeds(COMP, fn, nSeed, nKnowns, nSensitivity, nUnknowns);
    if (s != OK) return (fmi3Status)s;
    return (fmi3Status)inst_derivatives(COMP, fn, unknowns, nUnknowns, knowns, nKnowns, seed,
                                        sensitivity, false);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    CHECK(fmi3GetAdjointDerivative);
    const char *fn = "fmi3GetAdjointDerivative";
    Status s = seeds(COMP, fn, nSeed, nUnknowns, nSensitivity, nKnowns);
    if (s != OK) return (fmi3Status)s;
    return (fmi3Status)inst_derivatives(COMP, fn, unknowns, nUnknowns, knowns, nKnowns, seed,
                                        sensitivity, true);
}

/* ---- configuration mode, clocks: not provided ---- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    CHECK(fmi3EnterConfigurationMode);
    return (fmi3Status)inst_unsupported(COMP, "fmi3EnterConfigurationMode",
                                        "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    CHECK(fmi3ExitConfigurationMode);
    return (fmi3Status)inst_unsupported(COMP, "fmi3ExitConfigurationMode",
                                        "the FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    CHECK(fmi3GetIntervalDecimal);
    (void)vr; (void)intervals; (void)qualifiers;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3GetIntervalDecimal", nvr);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    CHECK(fmi3GetIntervalFraction);
    (void)vr; (void)counters; (void)resolutions; (void)qualifiers;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3GetIntervalFraction", nvr);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    CHECK(fmi3GetShiftDecimal);
    (void)vr; (void)shifts;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3GetShiftDecimal", nvr);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    CHECK(fmi3GetShiftFraction);
    (void)vr; (void)counters; (void)resolutions;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3GetShiftFraction", nvr);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    CHECK(fmi3SetIntervalDecimal);
    (void)vr; (void)intervals;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3SetIntervalDecimal", nvr);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    CHECK(fmi3SetIntervalFraction);
    (void)vr; (void)counters; (void)resolutions;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3SetIntervalFraction", nvr);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    CHECK(fmi3SetShiftDecimal);
    (void)vr; (void)shifts;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3SetShiftDecimal", nvr);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    CHECK(fmi3SetShiftFraction);
    (void)vr; (void)counters; (void)resolutions;
    return (fmi3Status)inst_no_such_type(COMP, "fmi3SetShiftFraction", nvr);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    CHECK(fmi3EvaluateDiscreteStates);
    return (fmi3Status)inst_check(COMP, "fmi3EvaluateDiscreteStates",
                                  StateInitializationMode | StateEventMode |
                                  StateContinuousTimeMode | StateStepComplete);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    CHECK(fmi3UpdateDiscreteStates);
    const char *fn = "fmi3UpdateDiscreteStates";
    /* FMI 3.0.2 section 2.2.1: no argument may be NULL unless the standard allows it, and
     * section 2.3.5 allows none here: refused before the update, so no contact switches */
    const void *out[] = {discreteStatesNeedUpdate, terminateSimulation,
                         nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged,
                         nextEventTimeDefined, nextEventTime};
    static const char *const names[] = {"discreteStatesNeedUpdate", "terminateSimulation",
                                        "nominalsOfContinuousStatesChanged",
                                        "valuesOfContinuousStatesChanged", "nextEventTimeDefined",
                                        "nextEventTime"};
    for (size_t i = 0; i < sizeof out / sizeof out[0]; i++)
        if (!out[i]) return (fmi3Status)inst_null_argument(COMP, fn, names[i]);
    Status s = inst_update_discrete_states(COMP, fn);
    if (s != OK) return (fmi3Status)s;
    /* a state event switches the model without a jump of the continuous states (and with
     * nothing left to iterate) */
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- model exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    CHECK(fmi3EnterContinuousTimeMode);
    return (fmi3Status)inst_enter_continuous_time_mode(COMP, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    CHECK(fmi3CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)   /* FMI 3.0.2 section 2.2.1 */
        return (fmi3Status)inst_null_argument(COMP, "fmi3CompletedIntegratorStep",
                                              !enterEventMode ? "enterEventMode"
                                                              : "terminateSimulation");
    Status s = inst_completed_integrator_step(COMP, "fmi3CompletedIntegratorStep");
    if (s != OK) return (fmi3Status)s;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    CHECK(fmi3SetTime);
    return (fmi3Status)inst_set_time(COMP, "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK(fmi3SetContinuousStates);
    return (fmi3Status)inst_set_states(COMP, "fmi3SetContinuousStates", continuousStates,
                                       nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    CHECK(fmi3GetContinuousStateDerivatives);
    return (fmi3Status)inst_get_derivatives(COMP, "fmi3GetContinuousStateDerivatives", derivatives,
                                            nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    CHECK(fmi3GetEventIndicators);
    return (fmi3Status)inst_get_event_indicators(COMP, "fmi3GetEventIndicators", eventIndicators,
                                                 nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK(fmi3GetContinuousStates);
    return (fmi3Status)inst_get_states(COMP, "fmi3GetContinuousStates", continuousStates,
                                       nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    CHECK(fmi3GetNominalsOfContinuousStates);
    return (fmi3Status)inst_get_nominals(COMP, "fmi3GetNominalsOfContinuousStates", nominals,
                                         nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    CHECK(fmi3GetNumberOfEventIndicators);
    Status s = inst_check_arrays(COMP, "fmi3GetNumberOfEventIndicators", ANY_STATE, 1,
                                 nEventIndicators, nEventIndicators);
    if (s == OK) *nEventIndicators = N_EVENT_INDICATORS;
    return (fmi3Status)s;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    CHECK(fmi3GetNumberOfContinuousStates);
    Status s = inst_check_arrays(COMP, "fmi3GetNumberOfContinuousStates", ANY_STATE, 1,
                                 nContinuousStates, nContinuousStates);
    if (s == OK) *nContinuousStates = COMP->type == ModelExchange ? N_STATES : 0;
    return (fmi3Status)s;
}

/* ---- co-simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CHECK(fmi3EnterStepMode);
    return (fmi3Status)inst_unsupported(COMP, "fmi3EnterStepMode",
                                        "no event mode in co-simulation (hasEventMode is false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    CHECK(fmi3GetOutputDerivatives);
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return (fmi3Status)inst_unsupported(COMP, "fmi3GetOutputDerivatives",
                                        "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    /* the state check is inst_*'s, with MASK_fmi3DoStep */
    (void)noSetFMUStatePriorToCurrentPoint;
    /* FMI 3.0.2 section 2.2.1: no output may be NULL; refused before the step is taken */
    const void *out[] = {eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime};
    static const char *const names[] = {"eventHandlingNeeded", "terminateSimulation",
                                        "earlyReturn", "lastSuccessfulTime"};
    for (size_t i = 0; i < sizeof out / sizeof out[0]; i++)
        if (!out[i]) return (fmi3Status)inst_null_argument(COMP, "fmi3DoStep", names[i]);
    Status s = inst_do_step(COMP, "fmi3DoStep", MASK_fmi3DoStep, currentCommunicationPoint, communicationStepSize);
    if (s == OK || inst_check(COMP, "fmi3DoStep", ANY_STATE) == OK) {
        if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
        if (terminateSimulation) *terminateSimulation = fmi3False;
        if (earlyReturn) *earlyReturn = fmi3False;
        if (lastSuccessfulTime) *lastSuccessfulTime = COMP->st.time;   /* unchanged if refused */
    }
    return (fmi3Status)s;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    CHECK(fmi3ActivateModelPartition);
    (void)clockReference; (void)activationTime;
    return (fmi3Status)inst_unsupported(COMP, "fmi3ActivateModelPartition",
                                        "scheduled execution is not supported");
}
