/* fmi2Functions.c: the FMI 2.0 API (co-simulation and model exchange) over instance.c.
 * Every function only converts FMI 2 types and names the call; the checks are in instance.c. */
#include <stdint.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "instance.h"

#define COMP ((ModelInstance *)c)

/* ---- the FMI 2.0 state table: where each function may be called -------------------------------
 * FMI 2.0.4, sections 3.2.3 (model exchange) and 4.2.4 (co-simulation). This FMU never enters
 * stepInProgress, stepFailed, stepCanceled or error (a refused call leaves the instance as it
 * was), so those columns are absent. FOR_CS / FOR_ME: the interface types a function exists
 * for. docs/native_fmu.md shows this table (tests/test_native_hardening.py compares them). */
#define INST StateInstantiated
#define INIT StateInitializationMode
#define EVENT StateEventMode
#define CONT StateContinuousTimeMode
#define STEP StateStepComplete
#define TERM StateTerminated

#define MASK_fmi2SetDebugLogging (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2SetupExperiment INST
#define MASK_fmi2EnterInitializationMode INST
#define MASK_fmi2ExitInitializationMode INIT
#define MASK_fmi2Terminate (EVENT | CONT | STEP)
#define MASK_fmi2Reset (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2GetReal (INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2GetInteger (INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2GetBoolean (INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2GetString (INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2SetReal (INST | INIT | EVENT | CONT | STEP)
#define MASK_fmi2SetInteger (INST | INIT | EVENT | STEP)
#define MASK_fmi2SetBoolean (INST | INIT | EVENT | STEP)
#define MASK_fmi2SetString (INST | INIT | EVENT | STEP)
#define MASK_fmi2GetFMUstate (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2SetFMUstate (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2FreeFMUstate (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2SerializedFMUstateSize (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2SerializeFMUstate (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2DeSerializeFMUstate (INST | INIT | EVENT | CONT | STEP | TERM)
#define MASK_fmi2GetDirectionalDerivative (INIT | EVENT | CONT | STEP | TERM)
/* model exchange */
#define MASK_fmi2EnterEventMode (FOR_ME | EVENT | CONT)
#define MASK_fmi2NewDiscreteStates (FOR_ME | EVENT)
#define MASK_fmi2EnterContinuousTimeMode (FOR_ME | EVENT)
#define MASK_fmi2CompletedIntegratorStep (FOR_ME | CONT)
/* event mode: condition 8, "only for a Pure Discrete-Time FMU" (this one has states) */
#define MASK_fmi2SetTime (FOR_ME | CONT)
#define MASK_fmi2SetContinuousStates (FOR_ME | CONT)
#define MASK_fmi2GetEventIndicators (FOR_ME | INIT | EVENT | CONT | TERM)
#define MASK_fmi2GetContinuousStates (FOR_ME | INIT | EVENT | CONT | TERM)
/* initialization mode: both x in the table of section 3.2.3 (and its FMI 2.0.1 note) */
#define MASK_fmi2GetDerivatives (FOR_ME | INIT | EVENT | CONT | TERM)
#define MASK_fmi2GetNominalsOfContinuousStates (FOR_ME | INST | INIT | EVENT | CONT | TERM)
/* co-simulation */
#define MASK_fmi2SetRealInputDerivatives (FOR_CS | INST | INIT | STEP)
#define MASK_fmi2GetRealOutputDerivatives (FOR_CS | STEP | TERM)
#define MASK_fmi2DoStep (FOR_CS | STEP)
#define MASK_fmi2CancelStep (FOR_CS)   /* stepInProgress only: never */
#define MASK_fmi2GetStatus (FOR_CS | STEP | TERM)
#define MASK_fmi2GetRealStatus (FOR_CS | STEP | TERM)
#define MASK_fmi2GetIntegerStatus (FOR_CS | STEP | TERM)
#define MASK_fmi2GetBooleanStatus (FOR_CS | STEP | TERM)
#define MASK_fmi2GetStringStatus (FOR_CS | STEP | TERM)

/* refuse a call outside its states, with the reason logged */
#define CHECK(name)                                                                        \
    do {                                                                                   \
        Status check_ = inst_check(COMP, #name, MASK_##name);                              \
        if (check_ != OK) return (fmi2Status)check_;                                       \
    } while (0)

static void log_sink(ModelInstance *comp, Status status, const char *category, const char *msg) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)comp->logger;
    /* The FMI 2 logger takes a printf format, and many hosts (fmpy among them) print the format
     * without expanding it: hand over the finished text, each '%' doubled so that it prints as
     * itself in the hosts that do expand it. */
    char text[2048];
    size_t n = 0;
    for (const char *c = msg; *c && n + 2 < sizeof text; c++) {
        if (*c == '%') text[n++] = '%';
        text[n++] = *c;
    }
    text[n] = '\0';
    logger((fmi2ComponentEnvironment)comp->environment, comp->instanceName, (fmi2Status)status,
           category, text);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK(fmi2SetDebugLogging);
    return (fmi2Status)inst_set_debug_logging(COMP, "fmi2SetDebugLogging", loggingOn != fmi2False,
                                              nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)visible;
    if (!functions || !functions->logger) return NULL;   /* FMI 2 requires the logger */
    InterfaceType type = fmuType == fmi2CoSimulation    ? CoSimulation
                         : fmuType == fmi2ModelExchange ? ModelExchange
                                                        : (InterfaceType)-1;   /* refused, logged */
    ModelInstance *comp = inst_create("fmi2Instantiate", instanceName, type,
                                      fmuGUID, 2, log_sink, (void *)functions->logger,
                                      functions->componentEnvironment, loggingOn != fmi2False);
    inst_set_resources(comp, fmuResourceLocation);
    return comp;
}

void fmi2FreeInstance(fmi2Component c) { inst_free(COMP); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    CHECK(fmi2SetupExperiment);
    (void)toleranceDefined;
    (void)tolerance;
    return (fmi2Status)inst_setup_experiment(COMP, "fmi2SetupExperiment", startTime,
                                             stopTimeDefined != fmi2False, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(fmi2EnterInitializationMode);
    return (fmi2Status)inst_enter_initialization(COMP, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(fmi2ExitInitializationMode);
    return (fmi2Status)inst_exit_initialization(COMP, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(fmi2Terminate);
    return (fmi2Status)inst_terminate(COMP, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(fmi2Reset); return (fmi2Status)inst_reset(COMP, "fmi2Reset"); }

/* ---- values ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    /* the state check is inst_*'s, with MASK_fmi2GetReal */
    return (fmi2Status)inst_get_reals(COMP, "fmi2GetReal", MASK_fmi2GetReal, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    /* the state check is inst_*'s, with MASK_fmi2SetReal */
    return (fmi2Status)inst_set_reals(COMP, "fmi2SetReal", MASK_fmi2SetReal, vr, nvr, value);
}

#define GET_CONVERTED(fn, TYPE, ctype, convert)                                            \
    Status s = inst_check_arrays(COMP, fn, AFTER_INSTANTIATION, nvr, vr, value);         \
    for (size_t i = 0; s == OK && i < nvr; i++) {                                          \
        double v;                                                                          \
        s = inst_get_one(COMP, fn, TYPE, vr[i], &v);                                       \
        if (s == OK) value[i] = (ctype)(convert);                                          \
    }                                                                                      \
    return (fmi2Status)inst_evaluated(COMP, fn, nvr, s);

/* every element checked before any is set: a refused call changes nothing */
#define SET_CONVERTED(fn, TYPE, convert)                                                   \
    Status s = inst_check_arrays(COMP, fn, StateInstantiated | StateInitializationMode |    \
                                 StateEventMode | StateContinuousTimeMode | StateStepComplete, \
                                 nvr, vr, value);                                          \
    for (size_t i = 0; s == OK && i < nvr; i++) s = inst_can_set(COMP, fn, TYPE, vr[i], convert); \
    for (size_t i = 0; s == OK && i < nvr; i++) s = inst_set_one(COMP, fn, TYPE, vr[i], convert); \
    return (fmi2Status)s;

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    CHECK(fmi2GetInteger);
    GET_CONVERTED("fmi2GetInteger", TYPE_INTEGER, fmi2Integer, v)
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    CHECK(fmi2GetBoolean);
    GET_CONVERTED("fmi2GetBoolean", TYPE_BOOLEAN, fmi2Boolean, v != 0.0 ? fmi2True : fmi2False)
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    CHECK(fmi2SetInteger);
    SET_CONVERTED("fmi2SetInteger", TYPE_INTEGER, (double)value[i])
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    CHECK(fmi2SetBoolean);
    SET_CONVERTED("fmi2SetBoolean", TYPE_BOOLEAN, value[i] != fmi2False ? 1.0 : 0.0)
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    CHECK(fmi2GetString);
    return (fmi2Status)inst_get_strings(COMP, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    CHECK(fmi2SetString);
    return (fmi2Status)inst_set_strings(COMP, "fmi2SetString", vr, nvr, value);
}

/* ---- FMU state ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2GetFMUstate);
    return (fmi2Status)inst_get_state(COMP, "fmi2GetFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(fmi2SetFMUstate);
    return (fmi2Status)inst_set_state(COMP, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2FreeFMUstate);
    return (fmi2Status)inst_free_state(COMP, "fmi2FreeFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK(fmi2SerializedFMUstateSize);
    return (fmi2Status)inst_serialized_size(COMP, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    CHECK(fmi2SerializeFMUstate);
    return (fmi2Status)inst_serialize(COMP, "fmi2SerializeFMUstate", FMUstate,
                                      (uint8_t *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK(fmi2DeSerializeFMUstate);
    return (fmi2Status)inst_deserialize(COMP, "fmi2DeSerializeFMUstate",
                                        (const uint8_t *)serializedState, size, (void **)FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    CHECK(fmi2GetDirectionalDerivative);
    return (fmi2Status)inst_derivatives(COMP, "fmi2GetDirectionalDerivative", vUnknown_ref,
                                        nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown, false);
}

/* ---- model exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK(fmi2EnterEventMode);
    return (fmi2Status)inst_enter_event_mode(COMP, "fmi2EnterEventMode");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    CHECK(fmi2NewDiscreteStates);
    /* the arguments before the update: a refused call switches no contact */
    if (!eventInfo) return (fmi2Status)inst_null_argument(COMP, "fmi2NewDiscreteStates", "eventInfo");
    Status s = inst_update_discrete_states(COMP, "fmi2NewDiscreteStates");
    if (s != OK) return (fmi2Status)s;
    /* a state event switches the model without a jump of the continuous states */
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK(fmi2EnterContinuousTimeMode);
    return (fmi2Status)inst_enter_continuous_time_mode(COMP, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    CHECK(fmi2CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        return (fmi2Status)inst_null_argument(COMP, "fmi2CompletedIntegratorStep",
                                              !enterEventMode ? "enterEventMode"
                                                              : "terminateSimulation");
    Status s = inst_completed_integrator_step(COMP, "fmi2CompletedIntegratorStep");
    if (s != OK) return (fmi2Status)s;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK(fmi2SetTime);
    return (fmi2Status)inst_set_time(COMP, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK(fmi2SetContinuousStates);
    return (fmi2Status)inst_set_states(COMP, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK(fmi2GetDerivatives);
    return (fmi2Status)inst_get_derivatives(COMP, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    CHECK(fmi2GetEventIndicators);
    return (fmi2Status)inst_get_event_indicators(COMP, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK(fmi2GetContinuousStates);
    return (fmi2Status)inst_get_states(COMP, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    CHECK(fmi2GetNominalsOfContinuousStates);
    return (fmi2Status)inst_get_nominals(COMP, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* ---- co-simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    CHECK(fmi2SetRealInputDerivatives);
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)inst_unsupported(COMP, "fmi2SetRealInputDerivatives",
                                        "canInterpolateInputs is false: give the rates dh_j instead");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    CHECK(fmi2GetRealOutputDerivatives);
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)inst_unsupported(COMP, "fmi2GetRealOutputDerivatives",
                                        "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    /* the state check is inst_*'s, with MASK_fmi2DoStep */
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)inst_do_step(COMP, "fmi2DoStep", MASK_fmi2DoStep, currentCommunicationPoint,
                                    communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(fmi2CancelStep);
    return (fmi2Status)inst_unsupported(COMP, "fmi2CancelStep", "doStep never runs asynchronously");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK(fmi2GetStatus);
    (void)s; (void)value;
    return (fmi2Status)inst_unsupported(COMP, "fmi2GetStatus", "doStep never runs asynchronously");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(fmi2GetRealStatus);
    if (s == fmi2LastSuccessfulTime && value &&
        inst_check(COMP, "fmi2GetRealStatus", AFTER_INSTANTIATION) == OK) {
        *value = COMP->st.time;
        return fmi2OK;
    }
    return (fmi2Status)inst_unsupported(COMP, "fmi2GetRealStatus",
                                        "only fmi2LastSuccessfulTime after instantiation");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK(fmi2GetIntegerStatus);
    (void)s; (void)value;
    return (fmi2Status)inst_unsupported(COMP, "fmi2GetIntegerStatus", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(fmi2GetBooleanStatus);
    if (s == fmi2Terminated && value &&
        inst_check(COMP, "fmi2GetBooleanStatus", AFTER_INSTANTIATION) == OK) {
        *value = fmi2False;   /* the FMU never asks to end the simulation */
        return fmi2OK;
    }
    return (fmi2Status)inst_unsupported(COMP, "fmi2GetBooleanStatus", "only fmi2Terminated");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    CHECK(fmi2GetStringStatus);
    (void)s; (void)value;
    return (fmi2Status)inst_unsupported(COMP, "fmi2GetStringStatus", "no string status");
}
