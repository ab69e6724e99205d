/* instance.h: the FMI-version-independent half of the glue (instance.c). fmi2Functions.c and
 * fmi3Functions.c are thin adapters over these calls: every check of the state machine, the
 * arguments and the variables is made here once, for both FMI versions.
 *
 * Each function takes the name of the FMI function it serves (for the logged reason) and
 * returns the status to hand back. A NULL or foreign instance pointer gives Error (nothing can
 * be logged without an instance).
 */
#ifndef PLATE3DOF_INSTANCE_H
#define PLATE3DOF_INSTANCE_H

#include <stdint.h>

#include "model.h"

/* the states a call is allowed in (ModelState bits); a mask may add the interface types the
 * call exists for (a mask without FOR_CS / FOR_ME: both). fmi2Functions.c and fmi3Functions.c
 * hold one such mask per FMI function, their standard's state table (docs/native_fmu.md). */
#define FOR_CS (1 << 8)
#define FOR_ME (1 << 9)
#define ANY_STATE (StateInstantiated | StateInitializationMode | StateEventMode | \
                   StateContinuousTimeMode | StateStepComplete | StateTerminated)
#define AFTER_INSTANTIATION (StateInitializationMode | StateEventMode | StateContinuousTimeMode | \
                             StateStepComplete | StateTerminated)

ModelInstance *inst_create(const char *fn, const char *instanceName, InterfaceType type,
                           const char *token, int fmiVersion, LogSink sink, void *logger,
                           void *environment, bool loggingOn);
void inst_free(ModelInstance *comp);

/* NULL/foreign pointer and state-machine check; logs the reason. */
Status inst_check(ModelInstance *comp, const char *fn, int allowedStates);
/* also checks that arrays are not NULL when n > 0 */
Status inst_check_arrays(ModelInstance *comp, const char *fn, int allowedStates, size_t n,
                         const void *a, const void *b);

Status inst_set_debug_logging(ModelInstance *comp, const char *fn, bool loggingOn,
                              size_t nCategories, const char *const categories[]);
Status inst_setup_experiment(ModelInstance *comp, const char *fn, double startTime,
                             bool stopTimeDefined, double stopTime);
Status inst_enter_initialization(ModelInstance *comp, const char *fn);
Status inst_exit_initialization(ModelInstance *comp, const char *fn);
Status inst_terminate(ModelInstance *comp, const char *fn);
Status inst_reset(ModelInstance *comp, const char *fn);

/* values: type is the FMI type of the call (TYPE_REAL, TYPE_BOOLEAN, TYPE_INTEGER) */
/* the calls of every step take the FMI function's mask (one state check per call) */
Status inst_get_reals(ModelInstance *comp, const char *fn, int allowedStates,
                      const ValueReference vr[], size_t n, double value[]);
Status inst_set_reals(ModelInstance *comp, const char *fn, int allowedStates,
                      const ValueReference vr[], size_t n, const double value[]);
/* one value of a non-Real type (the caller converts); inst_check_arrays first */
Status inst_get_one(ModelInstance *comp, const char *fn, VariableType type, ValueReference vr,
                    double *value);
Status inst_set_one(ModelInstance *comp, const char *fn, VariableType type, ValueReference vr,
                    double value);
/* would inst_set_one accept this value now? (a set call checks every element first, so that a
 * refused call changes nothing) */
Status inst_can_set(ModelInstance *comp, const char *fn, VariableType type, ValueReference vr,
                    double value);
/* String variables (text copied in and out; a String get returns a pointer into the
 * instance, valid until the next call on it) */
Status inst_get_strings(ModelInstance *comp, const char *fn, const ValueReference vr[], size_t n,
                        const char *value[]);
Status inst_set_strings(ModelInstance *comp, const char *fn, const ValueReference vr[], size_t n,
                        const char *const value[]);
/* the resources folder from FMI 2's fmuResourceLocation (a file: URI) or FMI 3's resourcePath
 * (a path); NULL or a URI of another scheme: none */
void inst_set_resources(ModelInstance *comp, const char *location);
/* a call for a type this FMU has no variables of */
Status inst_no_such_type(ModelInstance *comp, const char *fn, size_t n);
/* a function the FMU does not provide (declared so in the modelDescription) */
Status inst_unsupported(ModelInstance *comp, const char *fn, const char *why);
/* a NULL output argument (checked before anything changes), named in the logged error */
Status inst_null_argument(ModelInstance *comp, const char *fn, const char *name);
/* a getter's status s for n values read: Warning (logged) instead of OK when a model-exchange
 * instance's time is past stopTime (see instance.c, me_past_stop) */
Status inst_evaluated(ModelInstance *comp, const char *fn, size_t n, Status s);

/* co-simulation */
Status inst_do_step(ModelInstance *comp, const char *fn, int allowedStates, double t, double dt);

/* model exchange */
Status inst_enter_event_mode(ModelInstance *comp, const char *fn);
Status inst_enter_continuous_time_mode(ModelInstance *comp, const char *fn);
Status inst_update_discrete_states(ModelInstance *comp, const char *fn);
Status inst_completed_integrator_step(ModelInstance *comp, const char *fn);
Status inst_set_time(ModelInstance *comp, const char *fn, double time);
Status inst_set_states(ModelInstance *comp, const char *fn, const double x[], size_t nx);
Status inst_get_states(ModelInstance *comp, const char *fn, double x[], size_t nx);
Status inst_get_derivatives(ModelInstance *comp, const char *fn, double dx[], size_t nx);
Status inst_get_nominals(ModelInstance *comp, const char *fn, double x[], size_t nx);
Status inst_get_event_indicators(ModelInstance *comp, const char *fn, double z[], size_t nz);

/* directional (adjoint = false) and adjoint derivatives: sensitivity = J seed or J^T seed,
 * J[i][j] = d unknown_i / d known_j */
Status inst_derivatives(ModelInstance *comp, const char *fn, const ValueReference unknowns[],
                        size_t nUnknowns, const ValueReference knowns[], size_t nKnowns,
                        const double seed[], double sensitivity[], bool adjoint);

/* FMU state: an opaque copy of comp->st with a header. Serialized, it is this header followed
 * by the bytes of the InstanceState; checksum is FNV-1a (64 bit) over the header (its checksum
 * field read as 0) and the body: a header edited in transit (its interface type, say) is
 * refused like an edited body (format version 3). */
#define STATE_TAG 0x50334453u      /* "P3DS" */
#define STATE_TOKEN_LEN 64
typedef struct {
    uint32_t tag;
    uint32_t version;   /* STATE_FORMAT_VERSION */
    uint64_t size;      /* header + InstanceState: another build's layout is refused */
    int32_t type;       /* InterfaceType */
    int32_t fmiVersion;
    char token[STATE_TOKEN_LEN];
    uint64_t checksum;  /* of a serialized state, header and body (0 in memory) */
} FMUStateHeader;
uint64_t inst_checksum(const uint8_t *bytes, size_t n);
/* the checksum a serialized state of SERIALIZED_STATE_SIZE bytes carries (see above) */
uint64_t inst_state_checksum(const uint8_t *bytes);
#define SERIALIZED_STATE_SIZE (sizeof(FMUStateHeader) + sizeof(InstanceState))

/* bring the lazily computed values (parameters, outputs) up to date, as any getter would; for
 * tests that compare instance states */
void inst_settle(ModelInstance *comp);

Status inst_get_state(ModelInstance *comp, const char *fn, void **state);
Status inst_set_state(ModelInstance *comp, const char *fn, const void *state);
Status inst_free_state(ModelInstance *comp, const char *fn, void **state);
Status inst_serialized_size(ModelInstance *comp, const char *fn, const void *state, size_t *size);
Status inst_serialize(ModelInstance *comp, const char *fn, const void *state, uint8_t *bytes,
                      size_t size);
Status inst_deserialize(ModelInstance *comp, const char *fn, const uint8_t *bytes, size_t size,
                        void **state);

#endif
