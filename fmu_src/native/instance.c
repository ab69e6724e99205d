/* instance.c: the FMI-version-independent glue (see instance.h, model.h). No model knowledge:
 * variables come from config.h's VARIABLES[], the physics from the model_* functions. */
#define PLATE3DOF_DEFINE_VARIABLES
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {"logStatusError", "logStatusWarning",
                                                          "logEvents"};

/* a live instance carries this tag, so a freed or foreign pointer is refused, not used */
#define INSTANCE_TAG 0x50334446u   /* "P3DF" */
/* FMI 3 declares the independent variable time; its value reference follows the table's */
#define VR_TIME N_VARIABLES

/* An FMU state as the host holds it: list links of its instance (freed at freeInstance if the
 * host does not), then the header and the instance state that serialization writes out. */
typedef struct SavedState {
    uint32_t tag;                    /* STATE_TAG while alive */
    ModelInstance *owner;
    struct SavedState *prev, *next;  /* owner's list */
    FMUStateHeader h;
    InstanceState st;
} SavedState;

#define SERIALIZED_SIZE SERIALIZED_STATE_SIZE

typedef struct {        /* ModelInstance behind a tag */
    uint32_t tag;
    ModelInstance comp;
} TaggedInstance;

static TaggedInstance *tagged(ModelInstance *comp) {
    return (TaggedInstance *)((char *)comp - offsetof(TaggedInstance, comp));
}

/* ---- logging ------------------------------------------------------------------------------ */

void logMessage(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...) {
    if (!comp || !comp->logSink || !comp->logger) return;
    if (category == LOG_EVENTS && !(comp->loggingOn && comp->logCategories[category])) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    comp->logSink(comp, status, LOG_CATEGORY_NAMES[category], msg);
}

static Status fail(ModelInstance *comp, const char *fn, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static Status fail(ModelInstance *comp, const char *fn, const char *fmt, ...) {
    char msg[900];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    logMessage(comp, Error, LOG_STATUS_ERROR, "%s: %s", fn, msg);
    return Error;
}

static const char *state_name(ModelState s) {
    switch (s) {
    case StateInstantiated: return "instantiated";
    case StateInitializationMode: return "initialization mode";
    case StateEventMode: return "event mode";
    case StateContinuousTimeMode: return "continuous-time mode";
    case StateStepComplete: return "step mode";
    case StateTerminated: return "terminated";
    }
    return "unknown";
}

static const char *type_name(VariableType t) {
    switch (t) {
    case TYPE_REAL: return "Real";
    case TYPE_BOOLEAN: return "Boolean";
    case TYPE_INTEGER: return "Integer";
    case TYPE_STRING: return "String";
    }
    return "?";
}

/* ---- checks -------------------------------------------------------------------------------- */

Status inst_check(ModelInstance *comp, const char *fn, int allowedStates) {
    if (!comp || tagged(comp)->tag != INSTANCE_TAG) return Error;   /* nobody to log to */
    if ((allowedStates & (FOR_CS | FOR_ME)) &&
        !(allowedStates & (comp->type == CoSimulation ? FOR_CS : FOR_ME)))
        return fail(comp, fn, "%s", comp->type == CoSimulation
                    ? "only for model exchange (this is a co-simulation instance)"
                    : "only for co-simulation (this model-exchange instance cannot step)");
    if (!(comp->st.state & allowedStates))
        return fail(comp, fn, "not allowed in state %s", state_name(comp->st.state));
    return OK;
}

Status inst_check_arrays(ModelInstance *comp, const char *fn, int allowedStates, size_t n,
                         const void *a, const void *b) {
    Status s = inst_check(comp, fn, allowedStates);
    if (s != OK) return s;
    if (n > 0 && (!a || !b)) return fail(comp, fn, "NULL array with %zu elements", n);
    return OK;
}

static bool valid_vr(ModelInstance *comp, const char *fn, ValueReference vr, VariableType type,
                     Status *status) {
    if (vr >= N_VARIABLES) {
        *status = fail(comp, fn, "unknown value reference %u (this FMU has 0..%d)", vr,
                       N_VARIABLES - 1);
        return false;
    }
    if (VARIABLES[vr].type != type) {
        *status = fail(comp, fn, "variable %s (value reference %u) is a %s, not a %s",
                       VARIABLES[vr].name, vr, type_name(VARIABLES[vr].type), type_name(type));
        return false;
    }
    return true;
}

/* ---- lazy recomputation -------------------------------------------------------------------- */

static bool inputs_finite(ModelInstance *comp, char *why, size_t len) {
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        if (VARIABLES[vr].causality == CAUSALITY_INPUT && VARIABLES[vr].type == TYPE_REAL &&
            !isfinite(comp->st.values[vr])) {
            snprintf(why, len, "input %s = %.17g breaks the rule: inputs must be finite",
                     VARIABLES[vr].name, comp->st.values[vr]);
            return false;
        }
    }
    return true;
}

static void update_parameters(ModelInstance *comp) {
    if (!comp->st.parametersChanged) return;
    comp->st.failure[0] = '\0';
    comp->st.parametersValid = model_parameters(comp, comp->st.failure, FAILURE_LEN);
    if (comp->st.parametersValid) comp->st.failure[0] = '\0';
    comp->st.parametersChanged = false;
    comp->st.dirty = true;
}

static void refresh(ModelInstance *comp) {
    update_parameters(comp);
    if (!comp->st.dirty) return;
    if (!comp->st.parametersValid) {
        model_invalid_outputs(comp);
    } else {
        /* in initialization mode the outputs show the initial state on the current inputs */
        if (comp->st.state == StateInitializationMode) model_initialize(comp);
        model_outputs(comp);
    }
    comp->st.dirty = false;
}

/* ---- life cycle ---------------------------------------------------------------------------- */

void inst_settle(ModelInstance *comp) { refresh(comp); }

static void set_defaults(ModelInstance *comp) {
    memset(&comp->st, 0, sizeof comp->st);
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        double s = VARIABLES[vr].start;
        comp->st.values[vr] = isnan(s) ? 0.0 : s;
    }
    for (int vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLES[vr].type == TYPE_STRING)
            snprintf(comp->st.strings[VARIABLES[vr].string_index], STRING_LEN, "%s",
                     VARIABLES[vr].start_string);
    comp->st.state = StateInstantiated;
    comp->st.parametersChanged = true;
    comp->st.dirty = true;
    model_reset(comp);
}

/* a refused instantiation says why through the host's logger, which an instance-to-be holds */
static ModelInstance *refuse_create(const char *fn, const char *instanceName, LogSink sink,
                                    void *logger, void *environment, const char *why) {
    ModelInstance tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.instanceName = (char *)(instanceName ? instanceName : "");
    tmp.logSink = sink;
    tmp.logger = logger;
    tmp.environment = environment;
    fail(&tmp, fn, "%s", why);
    return NULL;
}

ModelInstance *inst_create(const char *fn, const char *instanceName, InterfaceType type,
                           const char *token, int fmiVersion, LogSink sink, void *logger,
                           void *environment, bool loggingOn) {
    if (!instanceName || !instanceName[0])   /* FMI: a non-empty string */
        return refuse_create(fn, instanceName, sink, logger, environment,
                             "instanceName is NULL or empty (it must be a non-empty string)");
    if (type != ModelExchange && type != CoSimulation)
        return refuse_create(fn, instanceName, sink, logger, environment,
                             "unknown fmuType (this FMU is fmi2ModelExchange or fmi2CoSimulation)");
    if (type == ModelExchange && !HAS_MODEL_EXCHANGE)
        return refuse_create(fn, instanceName, sink, logger, environment,
                             "this FMU has no model-exchange interface (co-simulation only)");
    TaggedInstance *t = (TaggedInstance *)calloc(1, sizeof(TaggedInstance));
    size_t len = strlen(instanceName) + 1;
    char *name = t ? (char *)malloc(len) : NULL;
    if (!name) {
        free(t);
        return refuse_create(fn, instanceName, sink, logger, environment, "out of memory");
    }
    ModelInstance *comp = &t->comp;
    comp->instanceName = name;
    memcpy(comp->instanceName, instanceName, len);
    comp->type = type;
    comp->fmiVersion = fmiVersion;
    comp->logSink = sink;
    comp->logger = logger;
    comp->environment = environment;
    comp->loggingOn = loggingOn;
    for (int i = 0; i < N_LOG_CATEGORIES; i++) comp->logCategories[i] = true;
    t->tag = INSTANCE_TAG;
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        fail(comp, fn, "instantiation token %s does not match this FMU's %s (modelDescription "
             "and binary from different builds?)", token ? token : "(NULL)", INSTANTIATION_TOKEN);
        inst_free(comp);
        return NULL;
    }
    set_defaults(comp);
    return comp;
}

static void unlink_state(SavedState *b) {
    ModelInstance *owner = b->owner;
    if (b->prev) b->prev->next = b->next;
    else if (owner) owner->savedStates = b->next;
    if (b->next) b->next->prev = b->prev;
    b->prev = b->next = NULL;
    b->owner = NULL;
}

static void free_saved(SavedState *b) {
    unlink_state(b);
    b->tag = 0;
    free(b);
}

void inst_free(ModelInstance *comp) {
    if (!comp || tagged(comp)->tag != INSTANCE_TAG) return;
    TaggedInstance *t = tagged(comp);
    t->tag = 0;
    while (comp->savedStates) free_saved((SavedState *)comp->savedStates);   /* the host's leftovers */
#ifdef MODEL_HAS_CACHE
    model_free(comp);
#endif
    free(comp->resourcePath);
    free(comp->instanceName);
    free(t);
}

Status inst_set_debug_logging(ModelInstance *comp, const char *fn, bool loggingOn,
                              size_t nCategories, const char *const categories[]) {
    Status s = inst_check_arrays(comp, fn, ANY_STATE, nCategories, categories, categories);
    if (s != OK) return s;
    for (size_t i = 0; i < nCategories; i++) {
        int found = -1;
        for (int c = 0; c < N_LOG_CATEGORIES; c++)
            if (categories[i] && strcmp(categories[i], LOG_CATEGORY_NAMES[c]) == 0) found = c;
        if (found < 0)
            return fail(comp, fn, "unknown log category %s (known: logStatusError, "
                        "logStatusWarning, logEvents)", categories[i] ? categories[i] : "(NULL)");
    }
    comp->loggingOn = loggingOn;
    for (int c = 0; c < N_LOG_CATEGORIES; c++) comp->logCategories[c] = nCategories == 0;
    for (size_t i = 0; i < nCategories; i++)
        for (int c = 0; c < N_LOG_CATEGORIES; c++)
            if (strcmp(categories[i], LOG_CATEGORY_NAMES[c]) == 0) comp->logCategories[c] = true;
    return OK;
}

Status inst_setup_experiment(ModelInstance *comp, const char *fn, double startTime,
                             bool stopTimeDefined, double stopTime) {
    Status s = inst_check(comp, fn, StateInstantiated);
    if (s != OK) return s;
    if (!isfinite(startTime)) return fail(comp, fn, "start time %.17g is not finite", startTime);
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return fail(comp, fn, "stopTime = %.17g breaks the rule: finite and >= startTime = %.17g",
                    stopTime, startTime);
    comp->st.time = startTime;
    comp->st.stopTimeDefined = stopTimeDefined;
    comp->st.stopTime = stopTimeDefined ? stopTime : 0.0;
    return OK;
}

/* past the stop time? (a tolerance for the round-off of a host's summed step sizes, the same as
 * for the communication point) */
static bool past_stop(const ModelInstance *comp, double t) {
    return comp->st.stopTimeDefined &&
           t > comp->st.stopTime + 1e-9 * fmax(1.0, fabs(comp->st.stopTime));
}

Status inst_enter_initialization(ModelInstance *comp, const char *fn) {
    Status s = inst_check(comp, fn, StateInstantiated);
    if (s != OK) return s;
    comp->st.state = StateInitializationMode;
    comp->st.dirty = true;
    return OK;
}

Status inst_exit_initialization(ModelInstance *comp, const char *fn) {
    Status s = inst_check(comp, fn, StateInitializationMode);
    if (s != OK) return s;
    update_parameters(comp);
    if (!comp->st.parametersValid)   /* stays in initialization mode: fix and call again */
        return fail(comp, fn, "invalid parameters, the FMU cannot start: %s", comp->st.failure);
    char why[256];
    if (!inputs_finite(comp, why, sizeof why)) return fail(comp, fn, "%s", why);
    model_initialize(comp);
    comp->st.state = comp->type == CoSimulation ? StateStepComplete : StateEventMode;
    comp->st.dirty = true;
    logMessage(comp, OK, LOG_EVENTS, "%s: initialized at t = %.17g", fn, comp->st.time);
    return OK;
}

Status inst_terminate(ModelInstance *comp, const char *fn) {
    Status s = inst_check(comp, fn, StateEventMode | StateContinuousTimeMode | StateStepComplete);
    if (s != OK) return s;
    comp->st.state = StateTerminated;
    return OK;
}

Status inst_reset(ModelInstance *comp, const char *fn) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    set_defaults(comp);
    return OK;
}

/* ---- values -------------------------------------------------------------------------------- */

static Status me_past_stop(ModelInstance *comp, const char *fn);

#define GET_STATES AFTER_INSTANTIATION
#define SET_STATES (StateInstantiated | StateInitializationMode | StateEventMode | \
                    StateContinuousTimeMode | StateStepComplete)

/* A value the FMU computed (an output, a calculated parameter) that is not a number: a Warning
 * with the reason, not OK (FMI: "a non-critical problem ... the computation may continue"; an
 * Error would declare the instance unusable, while the host can fix the cause: a parameter, an
 * input). The value itself is handed over unchanged (NaN or inf). */
static Status check_computed(ModelInstance *comp, const char *fn, ValueReference vr, double v) {
    if (isfinite(v) || VARIABLES[vr].causality == CAUSALITY_INPUT ||
        (VARIABLES[vr].causality == CAUSALITY_PARAMETER)) return OK;
    if (!comp->st.parametersValid)
        logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: %s = %.17g is not a number: the "
                   "parameters are invalid: %s", fn, VARIABLES[vr].name, v, comp->st.failure);
    else
        logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: %s = %.17g is not finite (inputs or "
                   "parameters beyond what double precision holds)", fn, VARIABLES[vr].name, v);
    return Warning;
}

Status inst_get_reals(ModelInstance *comp, const char *fn, int allowedStates,
                      const ValueReference vr[], size_t n, double value[]) {
    Status s = inst_check_arrays(comp, fn, allowedStates & (GET_STATES | FOR_CS | FOR_ME), n, vr,
                                 value);
    if (s != OK) return s;
    refresh(comp);   /* lazy: brings the outputs up to date, changes nothing the host set */
    double z = 0.0;   /* stays 0 unless a value is NaN or infinite (0 * x = 0 for finite x) */
    for (size_t i = 0; i < n; i++) {
        ValueReference r = vr[i];
        if (r < N_VARIABLES && VARIABLES[r].type == TYPE_REAL) {   /* the hot path */
            value[i] = comp->st.values[r];
            z += 0.0 * value[i];
        } else if (r == VR_TIME && comp->fmiVersion == 3) {   /* FMI 3's independent variable */
            value[i] = comp->st.time;
        } else if (!valid_vr(comp, fn, r, TYPE_REAL, &s)) {
            return s;
        }
    }
    if (z == 0.0) return n > 0 ? me_past_stop(comp, fn) : OK;
    for (size_t i = 0; i < n; i++)   /* which one, and did the FMU compute it? */
        if (vr[i] < N_VARIABLES && !isfinite(value[i]) &&
            check_computed(comp, fn, vr[i], value[i]) != OK) return Warning;
    return n > 0 ? me_past_stop(comp, fn) : OK;
}

Status inst_get_one(ModelInstance *comp, const char *fn, VariableType type, ValueReference vr,
                    double *value) {
    Status s;
    if (!valid_vr(comp, fn, vr, type, &s)) return s;
    refresh(comp);
    *value = comp->st.values[vr];
    return OK;
}

/* the index of a model-exchange instance's continuous state held by variable vr, or -1 */
static int state_index(const ModelInstance *comp, ValueReference vr) {
    if (comp->type != ModelExchange) return -1;
    for (int i = 0; i < N_STATES; i++)
        if (STATE_VR[i] == vr) return i;
    return -1;
}

/* may this variable be set now? */
static Status settable(ModelInstance *comp, const char *fn, ValueReference vr, double value) {
    const VariableInfo *v = &VARIABLES[vr];
    ModelState st = comp->st.state;
    /* a continuous-time state: in continuous-time mode (FMI 2.0.4 section 3.2.3, condition 5;
     * FMI 3.0.2 section 3.2.1), in FMI 3 also in event mode (section 2.3.5: "continuous-time
     * states with reinit = false", this FMU's states) */
    if (state_index(comp, vr) >= 0 &&
        (st == StateContinuousTimeMode || (st == StateEventMode && comp->fmiVersion == 3))) {
        if (!isfinite(value))
            return fail(comp, fn, "continuous state %s = %.17g refused: states must be finite",
                        v->name, value);
        return OK;
    }
    switch (v->causality) {
    case CAUSALITY_INPUT:
        return OK;   /* every state in SET_STATES */
    case CAUSALITY_PARAMETER:
        if (v->fixed && !(st & (StateInstantiated | StateInitializationMode)))
            return fail(comp, fn, "parameter %s is fixed: it cannot change after initialization "
                        "(value %.17g refused)", v->name, value);
        if (st == StateContinuousTimeMode)
            return fail(comp, fn, "tunable parameter %s can change only in event mode, not in "
                        "continuous-time mode (value %.17g refused)", v->name, value);
        return OK;
    default:
        if (state_index(comp, vr) >= 0)
            return fail(comp, fn, "continuous state %s can be set only in continuous-time mode%s "
                        "(value %.17g refused in %s)", v->name,
                        comp->fmiVersion == 3 ? " and event mode" : "", value, state_name(st));
        return fail(comp, fn, "variable %s is not a parameter or an input: it cannot be set "
                    "(value %.17g refused)", v->name, value);
    }
}

Status inst_can_set(ModelInstance *comp, const char *fn, VariableType type, ValueReference vr,
                    double value) {
    Status s;
    if (!valid_vr(comp, fn, vr, type, &s)) return s;
    return settable(comp, fn, vr, value);
}

static void apply_value(ModelInstance *comp, ValueReference vr, double value) {
    comp->st.values[vr] = value;
    comp->st.dirty = true;
#ifdef MODEL_INPUTS_SET_HOOK
    if (VARIABLES[vr].causality == CAUSALITY_INPUT) model_inputs_set(comp);
#endif
    int i = state_index(comp, vr);
    if (i >= 0 && N_STATES > 0) {   /* the model holds the states (settable() allowed it) */
        double x[N_STATES > 0 ? N_STATES : 1];
        model_get_states(comp, x);
        x[i] = value;
        model_set_states(comp, x);
    }
    if (VARIABLES[vr].causality == CAUSALITY_PARAMETER) comp->st.parametersChanged = true;
}

Status inst_set_reals(ModelInstance *comp, const char *fn, int allowedStates,
                      const ValueReference vr[], size_t n, const double value[]) {
    Status s = inst_check_arrays(comp, fn, allowedStates & (SET_STATES | FOR_CS | FOR_ME), n, vr,
                                 value);
    if (s != OK) return s;
    bool inputsOnly = true;   /* the hot path: Real inputs, settable in every SET_STATES state */
    for (size_t i = 0; i < n; i++) {
        ValueReference r = vr[i];
        if (r < N_VARIABLES && VARIABLES[r].causality == CAUSALITY_INPUT &&
            VARIABLES[r].type == TYPE_REAL) continue;
        inputsOnly = false;
        if ((s = inst_can_set(comp, fn, TYPE_REAL, r, value[i])) != OK) return s;   /* nothing set */
    }
    if (inputsOnly) {
        for (size_t i = 0; i < n; i++) comp->st.values[vr[i]] = value[i];
        if (n > 0) comp->st.dirty = true;
#ifdef MODEL_INPUTS_SET_HOOK
        if (n > 0) model_inputs_set(comp);
#endif
    } else {
        for (size_t i = 0; i < n; i++) apply_value(comp, vr[i], value[i]);
    }
    return OK;
}

Status inst_set_one(ModelInstance *comp, const char *fn, VariableType type, ValueReference vr,
                    double value) {
    Status s = inst_can_set(comp, fn, type, vr, value);
    if (s != OK) return s;
    apply_value(comp, vr, value);
    return OK;
}

Status inst_get_strings(ModelInstance *comp, const char *fn, const ValueReference vr[], size_t n,
                        const char *value[]) {
    Status s = inst_check_arrays(comp, fn, GET_STATES, n, vr, value);
    if (s != OK) return s;
    for (size_t i = 0; i < n; i++) {
        if (!valid_vr(comp, fn, vr[i], TYPE_STRING, &s)) return s;
        value[i] = comp->st.strings[VARIABLES[vr[i]].string_index];
    }
    return OK;
}

Status inst_set_strings(ModelInstance *comp, const char *fn, const ValueReference vr[], size_t n,
                        const char *const value[]) {
    Status s = inst_check_arrays(comp, fn, SET_STATES, n, vr, value);
    if (s != OK) return s;
    for (size_t i = 0; i < n; i++) {   /* check all first: a refused call changes nothing */
        if (!valid_vr(comp, fn, vr[i], TYPE_STRING, &s)) return s;
        if (!value[i]) return fail(comp, fn, "String %s set to NULL", VARIABLES[vr[i]].name);
        if ((s = settable(comp, fn, vr[i], NAN)) != OK) return s;
        if (strlen(value[i]) >= STRING_LEN)
            return fail(comp, fn, "String %s is %zu bytes long: at most %d are held (refused)",
                        VARIABLES[vr[i]].name, strlen(value[i]), STRING_LEN - 1);
    }
    for (size_t i = 0; i < n; i++) {
        snprintf(comp->st.strings[VARIABLES[vr[i]].string_index], STRING_LEN, "%s", value[i]);
        comp->st.dirty = true;
        if (VARIABLES[vr[i]].causality == CAUSALITY_PARAMETER) comp->st.parametersChanged = true;
    }
    return OK;
}

static int hex_digit(char c) {
    return (c >= '0' && c <= '9') ? c - '0' : (c >= 'a' && c <= 'f') ? c - 'a' + 10
         : (c >= 'A' && c <= 'F') ? c - 'A' + 10 : -1;
}

void inst_set_resources(ModelInstance *comp, const char *location) {
    if (!comp || !location || !location[0]) return;
    const char *p = location;
    if (comp->fmiVersion == 2) {   /* file:///C:/x, file:/x, file://host/x -> a path */
        if (strncmp(p, "file:", 5) != 0) return;
        p += 5;
        if (p[0] == '/' && p[1] == '/') {
            p += 2;
            if (*p != '/') { const char *slash = strchr(p, '/'); if (!slash) return; p = slash; }
        }
#ifdef _WIN32
        if (p[0] == '/' && p[1] && p[2] == ':') p++;   /* /C:/dir -> C:/dir */
#endif
    }
    size_t len = strlen(p);
    char *path = (char *)malloc(len + 1);
    if (!path) return;
    size_t o = 0;
    for (size_t i = 0; i < len; i++) {   /* percent-decoding (FMI 2 URIs only) */
        int a, b;
        if (comp->fmiVersion == 2 && p[i] == '%' && i + 2 < len &&
            (a = hex_digit(p[i + 1])) >= 0 && (b = hex_digit(p[i + 2])) >= 0) {
            path[o++] = (char)(a * 16 + b);
            i += 2;
        } else {
            path[o++] = p[i];
        }
    }
    while (o > 1 && (path[o - 1] == '/' || path[o - 1] == '\\')) o--;   /* no trailing slash */
    path[o] = '\0';
    free(comp->resourcePath);
    comp->resourcePath = path;
}

Status inst_no_such_type(ModelInstance *comp, const char *fn, size_t n) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    if (n == 0) return OK;
    return fail(comp, fn, "this FMU has no variables of this type");
}

Status inst_null_argument(ModelInstance *comp, const char *fn, const char *name) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    return fail(comp, fn, "argument %s is NULL: the result is written there (FMI 3.0.2 section "
                "2.2.1: no argument may be NULL unless the standard allows it; FMI 2.0.4 allows "
                "none here); nothing was changed", name);
}

Status inst_unsupported(ModelInstance *comp, const char *fn, const char *why) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    return fail(comp, fn, "not supported: %s", why);
}

/* ---- co-simulation ------------------------------------------------------------------------- */

Status inst_do_step(ModelInstance *comp, const char *fn, int allowedStates, double t, double dt) {
    Status s = inst_check(comp, fn, (allowedStates & StateStepComplete) | FOR_CS);
    if (s != OK) return s;
    if (!(dt > 0) || !isfinite(dt))
        return fail(comp, fn, "step at t = %.17g refused: communication step size %.17g breaks "
                    "the rule: step size > 0 and finite", t, dt);
    double tol = 1e-9 * fmax(1.0, fabs(comp->st.time));
    if (!isfinite(t) || fabs(t - comp->st.time) > tol)
        return fail(comp, fn, "step refused: current communication point %.17g differs from the "
                    "FMU's time %.17g", t, comp->st.time);
    if (past_stop(comp, t + dt))   /* FMI 2.0.4 and 3.0: computing past stopTime is an error */
        return fail(comp, fn, "step from t = %.17g by %.17g refused: it ends past stopTime = "
                    "%.17g (set in %s)", t, dt, comp->st.stopTime,
                    comp->fmiVersion == 2 ? "fmi2SetupExperiment" : "fmi3EnterInitializationMode");
    update_parameters(comp);
    if (!comp->st.parametersValid)
        return fail(comp, fn, "step at t = %.17g refused: %s", t, comp->st.failure);
    char why[FAILURE_LEN];
    if (!inputs_finite(comp, why, sizeof why))
        return fail(comp, fn, "step at t = %.17g refused: %s", t, why);
    why[0] = '\0';
    s = model_do_step(comp, dt, why, sizeof why);
    if (s != OK) return fail(comp, fn, "step at t = %.17g refused: %s", t, why);
    comp->st.time = t + dt;
    comp->st.dirty = true;
    return OK;
}

/* ---- model exchange ------------------------------------------------------------------------ */

/* Model exchange past stopTime (FMI 2.0.4 section 2.1.6, FMI 3.0.2 section 2.3.2: "if the
 * environment tries to compute past stopTime the FMU has to return Error"). The host computes
 * the solution; it advances it with CompletedIntegratorStep and EnterEventMode, which refuse a
 * time past stopTime with Error (me_refuse_past_stop). A variable-step integrator also
 * evaluates the right-hand side past its output time before it interpolates back to it (CVode
 * in its normal mode, fmpy's default: fmpy defines stopTime for model exchange, its
 * simulate_fmu passes set_stop_time=True to setupExperiment / enterInitializationMode): those
 * trial evaluations (SetTime, GetReal and the other getters, GetDerivatives,
 * GetEventIndicators, GetDirectionalDerivative) are answered with Warning and the reason
 * logged, the values computed, so that such an integrator can reach stopTime itself. */
static Status me_past_stop(ModelInstance *comp, const char *fn) {
    if (comp->type != ModelExchange || !past_stop(comp, comp->st.time)) return OK;
    logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: time %.17g is past stopTime = %.17g: "
               "the values are an integrator's trial evaluation, not results (a step or an event "
               "past stopTime is refused)", fn, comp->st.time, comp->st.stopTime);
    return Warning;
}

static Status me_refuse_past_stop(ModelInstance *comp, const char *fn) {
    if (!past_stop(comp, comp->st.time)) return OK;
    return fail(comp, fn, "time %.17g is past stopTime = %.17g (set in %s): the solution cannot "
                "advance past stopTime (FMI 2.0.4 section 2.1.6, FMI 3.0.2 section 2.3.2); "
                "set the time back to stopTime or before", comp->st.time, comp->st.stopTime,
                comp->fmiVersion == 2 ? "fmi2SetupExperiment" : "fmi3EnterInitializationMode");
}

Status inst_evaluated(ModelInstance *comp, const char *fn, size_t n, Status s) {
    if (s != OK || n == 0) return s;
    return me_past_stop(comp, fn);
}

static Status me_check(ModelInstance *comp, const char *fn, int allowedStates) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    if (comp->type != ModelExchange) return fail(comp, fn, "only for model exchange");
    return inst_check(comp, fn, allowedStates);
}

Status inst_enter_event_mode(ModelInstance *comp, const char *fn) {
    Status s = me_check(comp, fn, StateEventMode | StateContinuousTimeMode);
    if (s == OK) s = me_refuse_past_stop(comp, fn);
    if (s != OK) return s;
    comp->st.state = StateEventMode;
    return OK;
}

Status inst_enter_continuous_time_mode(ModelInstance *comp, const char *fn) {
    Status s = me_check(comp, fn, StateEventMode);
    if (s != OK) return s;
    comp->st.state = StateContinuousTimeMode;
    return OK;
}

Status inst_update_discrete_states(ModelInstance *comp, const char *fn) {
    Status s = me_check(comp, fn, StateEventMode);
#if N_EVENT_INDICATORS > 0   /* a state event: the model switches (no state jump) */
    if (s != OK) return s;
    refresh(comp);
    if (!comp->st.parametersValid) return fail(comp, fn, "%s", comp->st.failure);
    char why[256];
    if (!inputs_finite(comp, why, sizeof why)) return fail(comp, fn, "%s", why);
    if (model_update_discrete_states(comp)) comp->st.dirty = true;
#endif
    return s;
}

Status inst_completed_integrator_step(ModelInstance *comp, const char *fn) {
    Status s = me_check(comp, fn, StateContinuousTimeMode);
    if (s == OK) s = me_refuse_past_stop(comp, fn);
    return s;
}

Status inst_set_time(ModelInstance *comp, const char *fn, double time) {
    /* continuous-time mode only: FMI 2.0.4 section 3.2.3 allows fmi2SetTime in event mode only
     * for a pure discrete-time FMU (condition 8), FMI 3.0.2 section 2.3.5 not at all */
    Status s = me_check(comp, fn, StateContinuousTimeMode);
    if (s != OK) return s;
    if (!isfinite(time)) return fail(comp, fn, "time %.17g is not finite", time);
    comp->st.time = time;
    comp->st.dirty = true;
    return me_past_stop(comp, fn);
}

static Status check_nx(ModelInstance *comp, const char *fn, size_t nx, size_t expected,
                       const char *what) {
    if (nx != expected)
        return fail(comp, fn, "%zu %s asked for, the FMU has %zu", nx, what, expected);
    return OK;
}

/* a model-exchange call on a vector of the N_STATES continuous states (or derivatives) */
static Status me_vector(ModelInstance *comp, const char *fn, int allowedStates, const void *x,
                        size_t nx, const char *what) {
    Status s = me_check(comp, fn, allowedStates);
    if (s == OK) s = inst_check_arrays(comp, fn, ANY_STATE, nx, x, x);
    if (s == OK) s = check_nx(comp, fn, nx, N_STATES, what);
    return s;
}

Status inst_set_states(ModelInstance *comp, const char *fn, const double x[], size_t nx) {
    Status s = me_vector(comp, fn, StateEventMode | StateContinuousTimeMode, x, nx,
                         "continuous states");
    if (s != OK) return s;
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(x[i]))
            return fail(comp, fn, "continuous state %s = %.17g refused: states must be finite",
                        VARIABLES[STATE_VR[i]].name, x[i]);
    if (N_STATES > 0) model_set_states(comp, x);
    comp->st.dirty = true;
    return OK;
}

Status inst_get_states(ModelInstance *comp, const char *fn, double x[], size_t nx) {
    Status s = me_vector(comp, fn, AFTER_INSTANTIATION, x, nx, "continuous states");
    if (s != OK) return s;
    refresh(comp);   /* in initialization mode: the initial state */
    if (N_STATES > 0) model_get_states(comp, x);
    for (size_t i = 0; i < nx; i++)   /* computed in initialization mode (or restored) */
        if (!isfinite(x[i])) {
            logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: continuous state %s = %.17g is "
                       "not finite (inputs or parameters beyond what double precision holds)",
                       fn, VARIABLES[STATE_VR[i]].name, x[i]);
            return Warning;
        }
    return OK;
}

Status inst_get_derivatives(ModelInstance *comp, const char *fn, double dx[], size_t nx) {
    Status s = me_vector(comp, fn, AFTER_INSTANTIATION, dx, nx, "derivatives");
    if (s != OK) return s;
    refresh(comp);
    if (!comp->st.parametersValid) return fail(comp, fn, "%s", comp->st.failure);
    char why[256];
    if (!inputs_finite(comp, why, sizeof why)) return fail(comp, fn, "%s", why);
    if (N_STATES > 0) model_get_derivatives(comp, dx);
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(dx[i])) {
            logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: derivative %s = %.17g is not "
                       "finite (states, inputs or parameters beyond what double precision holds)",
                       fn, VARIABLES[DERIVATIVE_VR[i]].name, dx[i]);
            return Warning;
        }
    return nx > 0 ? me_past_stop(comp, fn) : OK;
}

Status inst_get_nominals(ModelInstance *comp, const char *fn, double x[], size_t nx) {
    Status s = me_vector(comp, fn, ANY_STATE, x, nx, "nominals");
    if (s != OK) return s;
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return OK;
}

Status inst_get_event_indicators(ModelInstance *comp, const char *fn, double z[], size_t nz) {
    Status s = me_check(comp, fn, AFTER_INSTANTIATION);
    if (s == OK) s = check_nx(comp, fn, nz, N_EVENT_INDICATORS, "event indicators");
#if N_EVENT_INDICATORS > 0
    if (s == OK) s = inst_check_arrays(comp, fn, ANY_STATE, nz, z, z);
    if (s != OK) return s;
    refresh(comp);   /* in initialization mode: the initial state */
    if (!comp->st.parametersValid) return fail(comp, fn, "%s", comp->st.failure);
    char why[256];
    if (!inputs_finite(comp, why, sizeof why)) return fail(comp, fn, "%s", why);
    model_get_event_indicators(comp, z);
    for (size_t i = 0; i < nz; i++)
        if (!isfinite(z[i])) {
            logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: event indicator %zu = %.17g is not "
                       "finite (states, inputs or parameters beyond what double precision holds)",
                       fn, i, z[i]);
            return Warning;
        }
    return me_past_stop(comp, fn);
#else
    (void)z;
    return s;
#endif
}

/* ---- directional and adjoint derivatives --------------------------------------------------- */

/* d unknown / d parameter in Initialization Mode, where the standard counts the parameters
 * among the knowns (FMI 2.0.4 section 2.1.9 and FMI 3.0.2 section 2.2.11: an InitialUnknown
 * that lists no dependencies depends on every parameter and input with initial = exact). The
 * statics and the initial state are nonlinear in the parameters and not differentiated by hand:
 * a central difference through the model's own parameter check and initialization, with the
 * step cbrt(eps) max(|p|, 1) (truncation and rounding balanced: about 1e-10 relative), on the
 * instance's state restored bit for bit afterwards (a model's parameter cache outside st is
 * keyed by the parameters it was built from). false: not such a pair, or the perturbed
 * parameters are invalid (the caller refuses with the reason). */
static bool parameter_partial(ModelInstance *comp, ValueReference unknown, ValueReference known,
                              double *d) {
    if (comp->st.state != StateInitializationMode ||
        VARIABLES[known].causality != CAUSALITY_PARAMETER ||
        VARIABLES[unknown].causality == CAUSALITY_PARAMETER ||
        VARIABLES[unknown].causality == CAUSALITY_INPUT) return false;
    InstanceState *saved = malloc(sizeof *saved);
    if (!saved) return false;
    *saved = comp->st;
    const double p = saved->values[known];
    const double h = 6.0554544523933395e-06 * fmax(fabs(p), 1.0);   /* cbrt(DBL_EPSILON) */
    double f[2];
    bool ok = true;
    for (int side = 0; side < 2 && ok; side++) {
        comp->st = *saved;
        comp->st.values[known] = side == 0 ? p + h : p - h;
        comp->st.parametersChanged = true;
        comp->st.dirty = true;
        refresh(comp);
        ok = comp->st.parametersValid;
        f[side] = comp->st.values[unknown];
    }
    comp->st = *saved;
    free(saved);
    if (ok) *d = (f[0] - f[1]) / (2.0 * h);
    return ok;
}

Status inst_derivatives(ModelInstance *comp, const char *fn, const ValueReference unknowns[],
                        size_t nUnknowns, const ValueReference knowns[], size_t nKnowns,
                        const double seed[], double sensitivity[], bool adjoint) {
    /* a directional derivative seeds the knowns and senses the unknowns, an adjoint one the
     * other way round (FMI 3.0.2 section 3.2.11): each array is checked against its own length */
    size_t nSeed = adjoint ? nUnknowns : nKnowns, nOut = adjoint ? nKnowns : nUnknowns;
    Status s = inst_check_arrays(comp, fn, AFTER_INSTANTIATION, nUnknowns, unknowns, unknowns);
    if (s == OK) s = inst_check_arrays(comp, fn, ANY_STATE, nKnowns, knowns, knowns);
    if (s == OK) s = inst_check_arrays(comp, fn, ANY_STATE, nSeed, seed, seed);
    if (s == OK) s = inst_check_arrays(comp, fn, ANY_STATE, nOut, sensitivity, sensitivity);
    if (s != OK) return s;
    for (size_t i = 0; i < nUnknowns; i++)
        if (!valid_vr(comp, fn, unknowns[i], TYPE_REAL, &s)) return s;
    for (size_t j = 0; j < nKnowns; j++)
        if (!valid_vr(comp, fn, knowns[j], TYPE_REAL, &s)) return s;
    refresh(comp);
    if (!comp->st.parametersValid) return fail(comp, fn, "%s", comp->st.failure);
    for (size_t k = 0; k < nOut; k++) sensitivity[k] = 0.0;
    for (size_t i = 0; i < nUnknowns; i++) {
        for (size_t j = 0; j < nKnowns; j++) {
            double d;
            bool byParameter = comp->st.state == StateInitializationMode &&
                               VARIABLES[knowns[j]].causality == CAUSALITY_PARAMETER;
            if (byParameter ? !parameter_partial(comp, unknowns[i], knowns[j], &d)
                            : !model_partial(comp, unknowns[i], knowns[j], &d)) {
                for (size_t k = 0; k < nOut; k++) sensitivity[k] = NAN;
                return fail(comp, fn, "no derivative of %s with respect to %s: the unknowns must "
                            "be outputs%s, the knowns inputs%s (in Initialization Mode also "
                            "parameters, within their valid range)", VARIABLES[unknowns[i]].name,
                            VARIABLES[knowns[j]].name,
                            comp->type == ModelExchange ? " or state derivatives" : "",
                            comp->type == ModelExchange ? " or continuous states" : "");
            }
            if (adjoint) sensitivity[j] += d * seed[i];
            else sensitivity[i] += d * seed[j];
        }
    }
    for (size_t k = 0; k < nOut; k++)
        if (!isfinite(sensitivity[k])) {
            logMessage(comp, Warning, LOG_STATUS_WARNING, "%s: sensitivity %zu = %.17g is not "
                       "finite (a seed or a partial derivative beyond double precision)", fn, k,
                       sensitivity[k]);
            return Warning;
        }
    return nOut > 0 ? me_past_stop(comp, fn) : OK;
}

/* ---- FMU state ----------------------------------------------------------------------------- */

static uint64_t fnv1a(uint64_t h, const uint8_t *bytes, size_t n) {
    for (size_t i = 0; i < n; i++) {
        h ^= bytes[i];
        h *= 1099511628211ull;
    }
    return h;
}

uint64_t inst_checksum(const uint8_t *bytes, size_t n) {   /* FNV-1a, 64 bit */
    return fnv1a(14695981039346656037ull, bytes, n);
}

uint64_t inst_state_checksum(const uint8_t *bytes) {
    FMUStateHeader h;   /* the header as written, its checksum field as 0 */
    memcpy(&h, bytes, sizeof h);
    h.checksum = 0;
    uint64_t sum = inst_checksum((const uint8_t *)&h, sizeof h);
    return fnv1a(sum, bytes + sizeof h, sizeof(InstanceState));
}

static void fill_header(const ModelInstance *comp, FMUStateHeader *h) {
    memset(h, 0, sizeof *h);
    h->tag = STATE_TAG;
    h->version = STATE_FORMAT_VERSION;
    h->size = SERIALIZED_SIZE;
    h->type = (int32_t)comp->type;
    h->fmiVersion = comp->fmiVersion;
    strncpy(h->token, INSTANTIATION_TOKEN, STATE_TOKEN_LEN - 1);
}

/* the layout: ours, of this build's format */
static Status check_format(ModelInstance *comp, const char *fn, const FMUStateHeader *h) {
    FMUStateHeader ref;
    fill_header(comp, &ref);
    if (h->tag != STATE_TAG || h->size != ref.size)
        return fail(comp, fn, "not an FMU state of this FMU (size %llu, expected %llu)",
                    (unsigned long long)h->size, (unsigned long long)ref.size);
    if (h->version != ref.version)
        return fail(comp, fn, "FMU state format version %u, expected %u", h->version, ref.version);
    return OK;
}

/* whose: this FMU build, FMI version and interface type (an ME instance has no step mode, a CS
 * instance no continuous states: a state moves only between instances of one type) */
static Status check_identity(ModelInstance *comp, const char *fn, const FMUStateHeader *h) {
    FMUStateHeader ref;
    fill_header(comp, &ref);
    if (memcmp(h->token, ref.token, STATE_TOKEN_LEN) != 0 || h->fmiVersion != ref.fmiVersion)
        return fail(comp, fn, "FMU state of another FMU build (token %.64s)", h->token);
    if (h->type != ref.type)
        return fail(comp, fn, "FMU state of a %s instance given to a %s instance",
                    h->type == CoSimulation ? "co-simulation" : "model-exchange",
                    comp->type == CoSimulation ? "co-simulation" : "model-exchange");
    return OK;
}

static Status check_header(ModelInstance *comp, const char *fn, const FMUStateHeader *h) {
    Status s = check_format(comp, fn, h);
    return s != OK ? s : check_identity(comp, fn, h);
}

/* a bool field read as the byte it is: any other value than 0 or 1 would be undefined
 * behaviour when loaded as a bool */
static int byte_at(const InstanceState *st, size_t offset) {
    return ((const unsigned char *)st)[offset];
}

bool check_step_cache(int count, int next, int capacity, const void *first_dt, size_t stride,
                      char *why, size_t len) {
    if (count < 0 || count > capacity || next < 0 || next >= capacity ||
        (count < capacity && next != count)) {
        snprintf(why, len, "step-size cache counters nDisc = %d, nextDisc = %d outside 0..%d",
                 count, next, capacity);
        return false;
    }
    for (int i = 0; i < count; i++) {
        double dt;
        memcpy(&dt, (const char *)first_dt + (size_t)i * stride, sizeof dt);
        if (!(dt > 0) || !isfinite(dt)) {
            snprintf(why, len, "cached step size %d is %.17g (> 0 and finite expected)", i, dt);
            return false;
        }
    }
    return true;
}

bool check_finite(const double *x, int n, const char *name, char *why, size_t len) {
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i])) {
            snprintf(why, len, "%s[%d] = %.17g is not finite", name, i, x[i]);
            return false;
        }
    return true;
}

static bool terminated_text(const char *text, size_t len) { return memchr(text, '\0', len) != NULL; }

/* Every field of a saved instance state that the glue uses, before it is restored: a state
 * handed in by the host may be forged or corrupt. */
static Status check_body(ModelInstance *comp, const char *fn, const InstanceState *st) {
    static const size_t flags[] = {offsetof(InstanceState, stopTimeDefined),
                                   offsetof(InstanceState, parametersChanged),
                                   offsetof(InstanceState, dirty),
                                   offsetof(InstanceState, parametersValid)};
    static const char *const flagNames[] = {"stopTimeDefined", "parametersChanged", "dirty",
                                            "parametersValid"};
    for (size_t i = 0; i < sizeof flags / sizeof flags[0]; i++)
        if (byte_at(st, flags[i]) > 1)
            return fail(comp, fn, "FMU state refused: flag %s holds %d (0 or 1 expected)",
                        flagNames[i], byte_at(st, flags[i]));
    int lifecycle;
    memcpy(&lifecycle, (const char *)st + offsetof(InstanceState, state), sizeof lifecycle);
    int allowed = StateInstantiated | StateInitializationMode | StateTerminated |
                  (comp->type == CoSimulation ? StateStepComplete
                                              : StateEventMode | StateContinuousTimeMode);
    if (lifecycle == 0 || (lifecycle & (lifecycle - 1)) || !(lifecycle & allowed))
        return fail(comp, fn, "FMU state refused: lifecycle state %d is not one of a %s instance",
                    lifecycle, comp->type == CoSimulation ? "co-simulation" : "model-exchange");
    if (!isfinite(st->time))
        return fail(comp, fn, "FMU state refused: time %.17g is not finite", st->time);
    if (byte_at(st, offsetof(InstanceState, stopTimeDefined)) && !isfinite(st->stopTime))
        return fail(comp, fn, "FMU state refused: stopTime %.17g is not finite", st->stopTime);
    if (!terminated_text(st->failure, FAILURE_LEN))
        return fail(comp, fn, "FMU state refused: the failure text is not terminated");
    for (int i = 0; i < (N_STRINGS > 0 ? N_STRINGS : 1); i++)
        if (!terminated_text(st->strings[i], STRING_LEN))
            return fail(comp, fn, "FMU state refused: String %d is not terminated", i);
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        double v = st->values[vr];
        if (VARIABLES[vr].type == TYPE_BOOLEAN && v != 0.0 && v != 1.0)
            return fail(comp, fn, "FMU state refused: Boolean %s holds %.17g", VARIABLES[vr].name, v);
        if (VARIABLES[vr].type == TYPE_INTEGER &&
            !(v == floor(v) && v >= -2147483648.0 && v <= 2147483647.0))
            return fail(comp, fn, "FMU state refused: Integer %s holds %.17g", VARIABLES[vr].name, v);
    }
#ifdef MODEL_CHECKS_DATA
    char why[256] = "";
    if (!model_check_data(&st->data, why, sizeof why))
        return fail(comp, fn, "FMU state refused: %s", why);
#endif
    return OK;
}

/* a state pointer the host hands back: ours (alive, of this FMU) and whole */
static Status check_saved(ModelInstance *comp, const char *fn, const SavedState *b) {
    if (b->tag != STATE_TAG) return fail(comp, fn, "not an FMU state of this FMU (freed?)");
    return check_header(comp, fn, &b->h);
}

static SavedState *new_saved(ModelInstance *comp) {
    SavedState *b = (SavedState *)malloc(sizeof *b);
    if (!b) return NULL;
    b->tag = STATE_TAG;
    b->owner = comp;
    b->prev = NULL;
    b->next = (SavedState *)comp->savedStates;
    if (b->next) b->next->prev = b;
    comp->savedStates = b;
    fill_header(comp, &b->h);
    return b;
}

Status inst_get_state(ModelInstance *comp, const char *fn, void **state) {
    Status s = inst_check_arrays(comp, fn, ANY_STATE, 1, state, state);
    if (s != OK) return s;
    SavedState *b = (SavedState *)*state;
    if (b && check_saved(comp, fn, b) != OK) return Error;   /* reuse only our own */
    if (!b && !(b = new_saved(comp))) return fail(comp, fn, "out of memory");
    b->st = comp->st;
    *state = b;
    return OK;
}

Status inst_set_state(ModelInstance *comp, const char *fn, const void *state) {
    Status s = inst_check_arrays(comp, fn, ANY_STATE, 1, state, state);
    if (s != OK) return s;
    const SavedState *b = (const SavedState *)state;
    if ((s = check_saved(comp, fn, b)) != OK) return s;
    if ((s = check_body(comp, fn, &b->st)) != OK) return s;   /* the instance as it was */
    comp->st = b->st;
    return OK;
}

Status inst_free_state(ModelInstance *comp, const char *fn, void **state) {
    Status s = inst_check(comp, fn, ANY_STATE);
    if (s != OK) return s;
    if (!state) return fail(comp, fn, "NULL pointer to the FMU state");
    if (*state && check_saved(comp, fn, (const SavedState *)*state) != OK) return Error;
    if (*state) free_saved((SavedState *)*state);
    *state = NULL;
    return OK;
}

Status inst_serialized_size(ModelInstance *comp, const char *fn, const void *state, size_t *size) {
    Status s = inst_check_arrays(comp, fn, ANY_STATE, 1, state, size);
    if (s != OK) return s;
    if ((s = check_saved(comp, fn, (const SavedState *)state)) != OK) return s;
    *size = SERIALIZED_SIZE;
    return OK;
}

Status inst_serialize(ModelInstance *comp, const char *fn, const void *state, uint8_t *bytes,
                      size_t size) {
    Status s = inst_check_arrays(comp, fn, ANY_STATE, 1, state, bytes);
    if (s != OK) return s;
    const SavedState *b = (const SavedState *)state;
    if ((s = check_saved(comp, fn, b)) != OK) return s;
    if (size != SERIALIZED_SIZE)
        return fail(comp, fn, "buffer of %zu bytes, the FMU state needs %zu", size,
                    (size_t)SERIALIZED_SIZE);
    FMUStateHeader h = b->h;
    h.checksum = 0;
    memcpy(bytes, &h, sizeof h);
    memcpy(bytes + sizeof h, &b->st, sizeof b->st);
    h.checksum = inst_state_checksum(bytes);
    memcpy(bytes, &h, sizeof h);
    return OK;
}

Status inst_deserialize(ModelInstance *comp, const char *fn, const uint8_t *bytes, size_t size,
                        void **state) {
    Status s = inst_check_arrays(comp, fn, ANY_STATE, 1, bytes, state);
    if (s != OK) return s;
    if (size != SERIALIZED_SIZE)
        return fail(comp, fn, "serialized FMU state of %zu bytes, expected %zu (another build?)",
                    size, (size_t)SERIALIZED_SIZE);
    FMUStateHeader h;
    memcpy(&h, bytes, sizeof h);
    if ((s = check_format(comp, fn, &h)) != OK) return s;
    /* the checksum before the header's claims: a header edited in transit is refused as corrupt,
     * an intact state of another type, build or FMI version by name */
    if (h.checksum != inst_state_checksum(bytes))
        return fail(comp, fn, "serialized FMU state refused: its checksum does not match its "
                    "header and contents (corrupt or altered)");
    if ((s = check_identity(comp, fn, &h)) != OK) return s;
    SavedState *b = new_saved(comp);
    if (!b) return fail(comp, fn, "out of memory");
    memcpy(&b->st, bytes + sizeof h, sizeof b->st);
    if ((s = check_body(comp, fn, &b->st)) != OK) {
        free_saved(b);
        return s;
    }
    /* caches derived from the parameters are rebuilt, not trusted: what came from outside is
     * the state proper (time, values, the model's state) */
    b->st.parametersChanged = true;
    b->st.dirty = true;
    *state = b;   /* a new state; whatever *state held is not ours to free */
    return OK;
}
