/* model.h: the model interface of the native FMUs and the per-instance data of the FMI glue.
 *
 * The glue (instance.c, fmi2Functions.c, fmi3Functions.c) knows no model: it reads the variable
 * table of the generated config.h (VARIABLES[], N_VARIABLES, value reference = index) and calls
 * the model_* functions below, which one model.c per model implements. The same three glue
 * files build the plate (plate/model.c), the copy FMU of the benchmarks (copy/model.c) and the
 * track-source FMUs; a new model needs only its model.c, its model_data.h and a config.h.
 *
 * What the glue does, so that a model.c does not:
 *  - keeps the value of every variable in comp->st.values[vr] (Real, Boolean 0/1, Integer as
 *    an exact double), initialised from VARIABLES[vr].start at instantiation and reset;
 *  - checks every call: instance pointer, state of the FMI state machine, NULL arrays, value
 *    references, variable types, causality and variability (an output or a calculated parameter
 *    is never set, but for an ME continuous state in continuous-time mode, FMI 3 also in event
 *    mode, through model_set_states; a fixed parameter only before initialization ends; a
 *    tunable one in co-simulation between steps and in model exchange in event mode), NaN/inf
 *    inputs before a
 *    step or a derivative evaluation, step size > 0 and finite;
 *  - calls model_parameters() once after any parameter change, before the next use, and
 *    model_outputs() once after any change of inputs, parameters or state (outputs are never
 *    recomputed per variable read);
 *  - logs through the FMI logger only (categories LOG_CATEGORY_NAMES), holds the FMU state as a
 *    copy of comp->st (so ModelData must be plain old data: no pointers, fixed-size arrays);
 *    a state handed back by the host (setFMUstate, deserialisation) is input like any other:
 *    its header (version, size, token), a serialized state's checksum and every field of the
 *    glue's part (lifecycle state, flags, time, strings, Boolean and Integer values) are
 *    checked before anything is copied, the model's part by model_check_data (below), and a
 *    deserialised state rebuilds every parameter-derived cache instead of trusting it;
 *  - frees at freeInstance the FMU states the host did not free.
 *
 * Every error the glue or the model reports leaves the instance as it was before the call (no
 * half-applied step, no state change): the host may fix the cause (a parameter, an input, the
 * step size) and call again, or reset.
 */
#ifndef PLATE3DOF_MODEL_H
#define PLATE3DOF_MODEL_H

#include <stdbool.h>
#include <stddef.h>

#include "config.h"       /* generated: MODEL_IDENTIFIER, VARIABLES[], N_VARIABLES, N_STATES... */
#include "model_data.h"   /* the model's own: typedef struct {...} ModelData; (plain old data) */

typedef unsigned int ValueReference;

typedef enum { OK = 0, Warning = 1, Discard = 2, Error = 3, Fatal = 4 } Status;

typedef enum { ModelExchange, CoSimulation } InterfaceType;

/* The FMI state machine (one bit each, so that a call lists the states it is allowed in). */
typedef enum {
    StateInstantiated = 1 << 0,        /* after instantiate and reset */
    StateInitializationMode = 1 << 1,
    StateEventMode = 1 << 2,           /* ME */
    StateContinuousTimeMode = 1 << 3,  /* ME */
    StateStepComplete = 1 << 4,        /* CS, FMI 3: step mode */
    StateTerminated = 1 << 5,
} ModelState;

/* Log categories, in the order of the modelDescription's LogCategories. Errors and warnings
 * are always passed to the logger (a refused call must say why even with logging off);
 * events only with logging on and the category enabled. */
typedef enum { LOG_STATUS_ERROR, LOG_STATUS_WARNING, LOG_EVENTS, N_LOG_CATEGORIES } LogCategory;
extern const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES];

#define FAILURE_LEN 512
/* 2: the stop time joined the instance state and a serialized state carries a checksum;
 * 3: the checksum covers the header too */
#define STATE_FORMAT_VERSION 3u

/* Everything an FMU state holds: the whole internal state of an instance, plain old data. */
typedef struct {
    double time;
    ModelState state;
    bool stopTimeDefined;     /* setupExperiment / enterInitializationMode: no step past it */
    double stopTime;
    bool parametersChanged;   /* model_parameters() must run before the next use */
    bool dirty;               /* outputs must be recomputed (model_outputs) */
    bool parametersValid;     /* result of the last model_parameters() */
    char failure[FAILURE_LEN];   /* why the parameters are invalid ("" when valid) */
    double values[N_VARIABLES];  /* every variable by value reference */
    char strings[N_STRINGS > 0 ? N_STRINGS : 1][STRING_LEN];   /* String variables' text */
    ModelData data;              /* the model's own state and cached data */
} InstanceState;

struct ModelInstance;
typedef void (*LogSink)(struct ModelInstance *comp, Status status, const char *category,
                        const char *message);

typedef struct ModelInstance {
    InstanceState st;
    InterfaceType type;
    char *instanceName;       /* owned copy */
    LogSink logSink;          /* set by fmi2Functions.c / fmi3Functions.c: calls the host's logger */
    void *logger;             /* the host's logger function (FMI 2 or 3 signature) */
    void *environment;        /* the host's componentEnvironment / instanceEnvironment */
    bool loggingOn;
    bool logCategories[N_LOG_CATEGORIES];
    int fmiVersion;           /* 2 or 3 */
    char *resourcePath;       /* owned: the FMU's resources folder as a file path, or NULL */
    void *savedStates;        /* the FMU states made for this instance and not yet freed (a list,
                                 freed at freeInstance) */
    void *modelCache;         /* a model's data derived from its parameters that is not state
                                 (so not in st: e.g. the sources' harmonics and tables); rebuilt
                                 from st by the model when needed, released by model_free */
} ModelInstance;

/* ---- what a model.c implements ----------------------------------------------------------- */

/* At instantiation and reset, after st.values holds the start values and st.data is zeroed. */
void model_reset(ModelInstance *comp);

/* Parameters changed: rebuild what derives from them (st.data) and set the calculated
 * parameters in st.values. Return true if the parameters are valid; else false with the reason
 * in failure (the caller's buffer of length len, e.g. "parameter m = -1.0 breaks the rule:
 * m > 0"). The glue refuses exitInitializationMode and every step while they are invalid. */
bool model_parameters(ModelInstance *comp, char *failure, size_t len);

/* Leaving initialization mode with valid parameters: set the initial state from the
 * parameters and the inputs in st.values. */
void model_initialize(ModelInstance *comp);

/* Compute every output (and anything else read by the host) into st.values: in co-simulation
 * and in initialization mode the values at st.time after the current inputs have acted; in
 * model exchange from the continuous states. Called only with valid parameters. */
void model_outputs(ModelInstance *comp);

/* When the parameters are invalid: the values the outputs show (e.g. NaN). */
void model_invalid_outputs(ModelInstance *comp);

/* Co-simulation: advance st.data from st.time by dt > 0 with the current inputs (all finite,
 * parameters valid). Return OK, or an error status with the reason in failure (then st.data
 * must be unchanged). */
Status model_do_step(ModelInstance *comp, double dt, char *failure, size_t len);

/* Model exchange (N_STATES continuous states, STATE_VRS / DERIVATIVE_VRS in config.h). */
void model_get_states(const ModelInstance *comp, double x[]);
void model_set_states(ModelInstance *comp, const double x[]);
void model_get_derivatives(ModelInstance *comp, double dx[]);

/* The exact partial derivative d unknown / d known at the current point for the current
 * interface type (CS: outputs wrt inputs, the step's jump rule included; ME: derivatives and
 * outputs wrt continuous states and inputs). Return false if the pair is not one the model
 * defines (the glue then reports the value references as not allowed). */
bool model_partial(const ModelInstance *comp, ValueReference unknown, ValueReference known,
                   double *value);

/* A saved state's model data before it is restored (setFMUstate of a state the host may have
 * forged or a deserialised one): return false, with the reason in why, if a field is outside
 * what the model can use safely (an index or counter out of range, a non-finite state). The
 * parameter-derived fields need no check when the model rebuilds them in model_parameters
 * (the glue calls it after deserialisation). Only models whose model_data.h defines
 * MODEL_CHECKS_DATA implement it; a model whose ModelData holds indices or counters must. */
bool model_check_data(const ModelData *data, char *why, size_t len);

/* For model_check_data: a step-size cache of `capacity` slots filled in order (count in
 * 0..capacity, next the slot to write: equal to count until the cache is full), its step sizes
 * (the double at first_dt + i * stride bytes: the dt field of slot i) > 0 and finite; and n
 * values x[] finite ("name[i]").
 * Each writes the reason into why and returns false when the rule is broken. */
bool check_step_cache(int count, int next, int capacity, const void *first_dt, size_t stride,
                      char *why, size_t len);
bool check_finite(const double *x, int n, const char *name, char *why, size_t len);

/* Model exchange with N_EVENT_INDICATORS > 0 (config.h) only: the event indicators z[] at the
 * current point (state events at their zero crossings), and the event-mode update after one
 * (return true if the model switched something: the glue marks the outputs for recomputing). */
#if N_EVENT_INDICATORS > 0
void model_get_event_indicators(ModelInstance *comp, double z[]);
bool model_update_discrete_states(ModelInstance *comp);
#endif

/* The host set an input (any setReal/setFloat64 of an input variable, before the values are
 * used): a model whose outputs after doStep differ until then (the wheelsets, issue 27: the
 * inputs at the end of their hold) is told here. Only models whose model_data.h defines
 * MODEL_INPUTS_SET_HOOK implement it. */
void model_inputs_set(ModelInstance *comp);

/* Freeing the instance: release comp->modelCache. Only models whose model_data.h defines
 * MODEL_HAS_CACHE implement it (the glue calls it only then). */
void model_free(ModelInstance *comp);

/* ---- what the glue gives a model.c -------------------------------------------------------- */

/* Log through the FMI logger (printf-style); LOG_STATUS_ERROR with status Error etc. */
void logMessage(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

#endif
