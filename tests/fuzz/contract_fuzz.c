/* contract_fuzz.c: random FMI call sequences against a native FMU, judged only by the FMI
 * standards' text and by public FMI calls (issue 33).
 *
 * Built by tests/fuzz_support.py (build_contract_fuzzer) with gcc -fsanitize=address,undefined
 * -fno-sanitize-recover=all, -DFMI_VERSION=2 or 3, together with the FMU's sources/ folder and
 * contract_model.h, a table the driver generates from the model's modelDescription.xml (names,
 * value references, causality, variability, initial with the standard's defaults, start values,
 * states, derivatives, outputs, initial unknowns, the number of event indicators). The fuzzer
 * includes no header of the FMU but the standard's fmiNFunctions.h: it cannot look inside an
 * instance and decides nothing from the FMU's code. Its oracles:
 *
 *  - the allowed-call tables transcribed from the standards (table() and may_set() below, each
 *    cell with its section): FMI 2.0.4 section 3.2.3 (model exchange, conditions 1-8 on which
 *    variables may be set) and section 4.2.4 (co-simulation); FMI 3.0.2 "Allowed Function
 *    Calls" of each state (2.3.1-2.3.8, 3.2.1, 4.2.1). A call the table forbids must answer
 *    Error ("forbidden" otherwise); an allowed call with valid arguments on an instance that
 *    was given only valid values must not answer Error ("refused"; a step refused by the
 *    model's documented Zeno rule is counted apart, "zeno_refused");
 *  - every Error: logged with status Error ("unlogged") and leaving every observable value of
 *    the instance as it was ("changed": all Real and Boolean variables, and in model exchange
 *    the states, derivatives and event indicators, read before and after);
 *  - values answered with OK are finite ("nonfinite"), nominals > 0 ("nominal"); the
 *    derivative variables read by GetReal equal GetDerivatives ("deriv_mismatch"); a value
 *    set is read back ("set_get"); FMI 3's GetNumberOf... equal the modelDescription
 *    ("count_mismatch");
 *  - stopTime (FMI 2.0.4 section 2.1.6, FMI 3.0.2 section 2.3.2): a co-simulation step past a
 *    defined stopTime, or a model-exchange CompletedIntegratorStep / EnterEventMode there
 *    (the solution advanced), answered other than Error; an evaluation there answered OK
 *    ("past_stop");
 *  - directional derivatives against central finite differences, for every unknown the standard
 *    defines in each mode (FMI 2.0.4 section 2.1.9, FMI 3.0.2 section 2.2.11): co-simulation
 *    outputs w.r.t. inputs; model exchange derivatives and outputs w.r.t. states (Continuous-
 *    Time Mode) and inputs; initial unknowns w.r.t. inputs and exact parameters in
 *    Initialization Mode ("dirder"; "dirder_refused" when the FMU refuses such a pair,
 *    "dirder_refused_param" when the known is a parameter: FMI 2.0.4 2.2.8 / FMI 3.0.2 2.4.8
 *    list the initial = exact variables among the knowns of Initialization Mode). Where
 *    the one-sided differences disagree (a kink) the FMU's value must match one side, else
 *    the point is skipped and counted (fd_kinks_skipped). FMI 3: the adjoint derivative
 *    against the same differences ("adjoint");
 *  - co-simulation: one step against two half steps from the same saved state, inputs held
 *    ("split": relative bound from the command line, 1e-12 for the linear plate);
 *  - FMU states: restored in the same instance and deserialized into a fresh instance of the
 *    same interface type, every observable identical ("roundtrip"); a state of the other
 *    interface type (pointer or serialized bytes) refused with Error ("cross_type"); a
 *    serialized state with one byte changed refused ("tampered_accepted");
 *  - NULL for every pointer argument: with n > 0, and every out-pointer (FMI 3.0.2 section
 *    2.2.1: no NULL argument unless the standard allows it), an Error with a logged message
 *    ("null_accepted", "unlogged"); arrays with n = 0 allowed ("null_n0_refused");
 *  - a time limit per call ("slow": over LIMIT_S seconds of CPU time; a call over HARD_S
 *    seconds of wall time ends the run with "hung 1"), the sanitizers (a report aborts the run; LeakSanitizer at exit), the
 *    live heap after every 1000th sequence, all instances freed ("memory": growing).
 *
 * Deliberate allowances (documented in docs/native_hosts.md):
 *  - model exchange past stopTime: an evaluation (GetReal, GetDerivatives, GetEventIndicators
 *    at a time past stopTime) may answer Warning, logged: a variable-step integrator evaluates
 *    past its output time before it interpolates back (CVode, fmpy's default), the project's
 *    reading of "compute past stopTime" (docs/native_fmu.md); OK there is a finding;
 *  - FMI 2 inputs may be set in Instantiated (condition 1 excludes them: "this does not include
 *    inputs as they do not have an initial attribute"), because importers such as fmpy set
 *    input start values there; the fuzzer counts neither answer as a finding;
 *  - after an Error the standards put the instance into an error state (FMI 2: "error",
 *    FMI 3 2.3.1: Terminated); the project promises that an Error leaves the instance as it was,
 *    so the fuzzer keeps the instance's state and holds the FMU to that promise;
 *  - cells the text leaves open are not judged (U below): FMI 2 GetXXX in Initialization Mode
 *    of variables outside condition 2, FMI 3 GetXXX in Instantiated (listed in the equations
 *    table of 2.3.2, not in its allowed calls), FMI 3's "GetXXX not after SetXXX without
 *    doStep" in Step Mode (a rule for the importer; the finite differences rely on it).
 *
 * Usage: contract_fuzz SEED N [SPLIT_TOL]   N random sequences (seeded, reproducible)
 * Output: one "key value" line per counter. Exit 0, or 3 on any finding.
 */
#define _POSIX_C_SOURCE 200809L
#include <float.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#if FMI_VERSION == 2
#include "fmi2Functions.h"
#else
#include "fmi3Functions.h"
#endif

typedef struct {
    const char *name;
    unsigned vr;
    char type;         /* R B I S */
    char causality;    /* p parameter, c calculatedParameter, i input, o output, l local, t independent */
    char variability;  /* k constant, f fixed, t tunable, d discrete, c continuous */
    char initial;      /* e exact, a approx, c calculated, 0 none */
    double start;
} CmVar;
#include "contract_model.h"

/* the live heap, from the sanitizer runtime (its header is not always installed) */
size_t __sanitizer_get_current_allocated_bytes(void);

#define LIMIT_S 2.0    /* a call over this is a finding */
#define HARD_S 30      /* a call over this ends the run */
#define MAXV (CM_N_VARS + 8)

/* ---- random numbers (xorshift64*) ---------------------------------------------------------- */
static uint64_t rng = 1;
static uint64_t rnd(void) {
    rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27;
    return rng * 2685821657736338717ull;
}
static unsigned below(unsigned n) { return n ? (unsigned)(rnd() % n) : 0; }
static double uniform(void) { return (double)(rnd() >> 11) / 9007199254740992.0; }
static int chance(double p) { return uniform() < p; }

/* ---- counters ------------------------------------------------------------------------------- */
#define FINDINGS(X) X(forbidden) X(refused) X(changed) X(unlogged) X(nonfinite) X(nominal) \
    X(deriv_mismatch) X(set_get) X(count_mismatch) X(past_stop) X(dirder) X(dirder_refused) \
    X(dirder_refused_param) \
    X(adjoint) X(split) X(roundtrip) X(cross_type) X(tampered_accepted) X(null_accepted) \
    X(null_n0_refused) X(slow) X(memory)
#define INFO(X) X(sequences) X(calls) X(errors) X(fd_checks) X(fd_kinks_matched) \
    X(fd_kinks_skipped) X(adjoint_checks) X(splits) X(split_skipped) X(roundtrips) \
    X(deserialized) X(tampered_refused) X(bytes_swept) X(cross_type_refused) X(null_checks) X(long_steps) \
    X(zeno_refused) X(max_call_us) X(heap_first) X(heap_last)
#define DECL(k) static long n_##k;
FINDINGS(DECL)
INFO(DECL)
static long seq_no;
static int verbose = 4;
static double split_tol = 1e-12;
static double max_long_step = 1e5;   /* CONTRACT_MAX_STEP: the longest step tried */

static void print_counters(void) {
#define PR(k) printf(#k " %ld\n", n_##k);
    FINDINGS(PR)
    INFO(PR)
    fflush(stdout);
}
static long total_findings(void) {
    long t = 0;
#define SUM(k) t += n_##k;
    FINDINGS(SUM)
    return t;
}

static char last_message[1000];   /* the FMU's last log message (reports; zeno_refused) */
static const char *cur_fn = "";   /* the FMI call under way (for the reports) */
static void finding(long *counter, const char *kind, const char *fmt, ...) {
    (*counter)++;
    if (verbose > 0 || getenv("CONTRACT_VERBOSE")) {
        if (verbose > 0) verbose--;
        va_list ap;
        va_start(ap, fmt);
        fprintf(stderr, "contract: %s (sequence %ld, call %ld, %s): ", kind, seq_no, n_calls, cur_fn);
        vfprintf(stderr, fmt, ap);
        if (getenv("CONTRACT_VERBOSE")) fprintf(stderr, " [last log: %s]", last_message);
        fputc('\n', stderr);
        va_end(ap);
    }
}
#define FIND(kind, ...) finding(&n_##kind, #kind, __VA_ARGS__)

/* ---- the logger and the per-call clock -------------------------------------------------------- */
static int logged_error;   /* a message with status Error (or worse) during the last call */

#if FMI_VERSION == 2
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    if (status >= fmi2Error) logged_error = 1;
    snprintf(last_message, sizeof last_message, "%s", message);
}
static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};
#else
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env; (void)category;
    if (status >= fmi3Error) logged_error = 1;
    snprintf(last_message, sizeof last_message, "%s", message);
}
#endif

static void on_alarm(int sig) {
    (void)sig;
    static const char msg[] = "contract: a call did not return within the hard limit\n";
    if (write(2, msg, sizeof msg - 1) < 0) { /* nothing to do */ }
    printf("hung 1\nhung_call %s\nhung_sequence %ld\n", cur_fn, seq_no);
    print_counters();
    _exit(3);
}

/* the limit is on the CPU time the call takes (a shared machine's load stretches the wall
 * time, not the work); the hard limit (alarm) is on the wall time */
static struct timespec t_begin;
static void begin(const char *fn) {
    cur_fn = fn;
    logged_error = 0;
    last_message[0] = 0;
    n_calls++;
    alarm(HARD_S);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t_begin);
}
static int end(int status) {
    struct timespec t1;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t1);
    alarm(0);
    double s = (double)(t1.tv_sec - t_begin.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t_begin.tv_nsec);
    if (s * 1e6 > (double)n_max_call_us) n_max_call_us = (long)(s * 1e6);
    if (s > LIMIT_S) FIND(slow, "%.2f s of CPU time", s);
    if (status >= 3) {
        n_errors++;
        if (!logged_error) FIND(unlogged, "status %d without a logged error", status);
    }
    return status;
}
#define CALL(fn, expr) (begin(fn), end((int)(expr)))

/* ---- the model, from contract_model.h --------------------------------------------------------- */
static const CmVar *var_of(unsigned vr) {
    for (int i = 0; i < CM_N_VARS; i++)
        if (CM_VARS[i].vr == vr) return &CM_VARS[i];
    return NULL;
}
static int is_state(unsigned vr) {
    for (int i = 0; i < CM_N_STATES; i++)
        if (CM_STATE_VR[i] == vr) return 1;
    return 0;
}
static int is_initial_unknown(unsigned vr) {
    for (int i = 0; i < CM_N_INITIAL; i++)
        if (CM_INITIAL_VR[i] == vr) return 1;
    return 0;
}
static unsigned reals[MAXV], bools[MAXV], inputs[MAXV], params[MAXV], real_outputs[MAXV],
    real_initial[MAXV];
static int n_reals, n_bools, n_inputs, n_params, n_real_outputs, n_real_initial;
static void classify(void) {
    for (int i = 0; i < CM_N_VARS; i++) {
        const CmVar *v = &CM_VARS[i];
        if (v->causality == 't') continue;   /* time: not read as a variable */
        if (v->type == 'R') reals[n_reals++] = v->vr;
        if (v->type == 'B') bools[n_bools++] = v->vr;
        if (v->type == 'R' && v->causality == 'i' && v->variability == 'c') inputs[n_inputs++] = v->vr;
        if (v->type == 'R' && v->causality == 'p' && v->variability != 'k' && v->initial == 'e')
            params[n_params++] = v->vr;
    }
    for (int i = 0; i < CM_N_OUTPUTS; i++)
        if (var_of(CM_OUTPUT_VR[i])->type == 'R') real_outputs[n_real_outputs++] = CM_OUTPUT_VR[i];
    for (int i = 0; i < CM_N_INITIAL; i++)
        if (var_of(CM_INITIAL_VR[i])->type == 'R') real_initial[n_real_initial++] = CM_INITIAL_VR[i];
}

/* ---- the FMI API, one shape for both versions ------------------------------------------------- */
#if FMI_VERSION == 2
typedef fmi2Component Inst;
typedef fmi2FMUstate FState;
#else
typedef fmi3Instance Inst;
typedef fmi3FMUState FState;
#endif

static Inst a_instantiate(int me, const char *name, const char *token) {
    Inst c;
    cur_fn = "Instantiate";
    n_calls++;
#if FMI_VERSION == 2
    c = fmi2Instantiate(name, me ? fmi2ModelExchange : fmi2CoSimulation, token, NULL, &CALLBACKS,
                        fmi2False, fmi2False);
#else
    if (me) c = fmi3InstantiateModelExchange(name, token, NULL, fmi3False, fmi3False, NULL, logger);
    else c = fmi3InstantiateCoSimulation(name, token, NULL, fmi3False, fmi3False, fmi3False,
                                         fmi3False, NULL, 0, NULL, logger, NULL);
#endif
    return c;
}
static void a_free(Inst c) {
    begin("FreeInstance");
#if FMI_VERSION == 2
    fmi2FreeInstance(c);
#else
    fmi3FreeInstance(c);
#endif
    end(0);
}
#if FMI_VERSION == 2
#define V(f) fmi2##f
#else
#define V(f) fmi3##f
#endif

static int a_get_real(Inst c, const unsigned *vr, size_t n, double *v) {
#if FMI_VERSION == 2
    return CALL("GetReal", fmi2GetReal(c, vr, n, v));
#else
    return CALL("GetFloat64", fmi3GetFloat64(c, vr, n, v, n));
#endif
}
static int a_set_real(Inst c, const unsigned *vr, size_t n, const double *v) {
#if FMI_VERSION == 2
    return CALL("SetReal", fmi2SetReal(c, vr, n, v));
#else
    return CALL("SetFloat64", fmi3SetFloat64(c, vr, n, v, n));
#endif
}
static int a_get_bool(Inst c, const unsigned *vr, size_t n, int *v) {
#if FMI_VERSION == 2
    return CALL("GetBoolean", fmi2GetBoolean(c, vr, n, v));
#else
    fmi3Boolean b[MAXV] = {0};
    int r = CALL("GetBoolean", fmi3GetBoolean(c, vr, n, v ? b : NULL, n));
    if (v) for (size_t i = 0; i < n; i++) v[i] = b[i];
    return r;
#endif
}
static int a_set_bool(Inst c, const unsigned *vr, size_t n, const int *v) {
#if FMI_VERSION == 2
    return CALL("SetBoolean", fmi2SetBoolean(c, vr, n, v));
#else
    fmi3Boolean b[MAXV];
    if (v) for (size_t i = 0; i < n; i++) b[i] = v[i] != 0;
    return CALL("SetBoolean", fmi3SetBoolean(c, vr, n, v ? b : NULL, n));
#endif
}
static int a_get_state(Inst c, FState *s) {
#if FMI_VERSION == 2
    return CALL("GetFMUstate", fmi2GetFMUstate(c, s));
#else
    return CALL("GetFMUState", fmi3GetFMUState(c, s));
#endif
}
static int a_set_state(Inst c, FState s) {
#if FMI_VERSION == 2
    return CALL("SetFMUstate", fmi2SetFMUstate(c, s));
#else
    return CALL("SetFMUState", fmi3SetFMUState(c, s));
#endif
}
static int a_free_state(Inst c, FState *s) {
#if FMI_VERSION == 2
    return CALL("FreeFMUstate", fmi2FreeFMUstate(c, s));
#else
    return CALL("FreeFMUState", fmi3FreeFMUState(c, s));
#endif
}
static int a_ser_size(Inst c, FState s, size_t *n) {
#if FMI_VERSION == 2
    return CALL("SerializedFMUstateSize", fmi2SerializedFMUstateSize(c, s, n));
#else
    return CALL("SerializedFMUStateSize", fmi3SerializedFMUStateSize(c, s, n));
#endif
}
static int a_serialize(Inst c, FState s, unsigned char *b, size_t n) {
#if FMI_VERSION == 2
    return CALL("SerializeFMUstate", fmi2SerializeFMUstate(c, s, (fmi2Byte *)b, n));
#else
    return CALL("SerializeFMUState", fmi3SerializeFMUState(c, s, b, n));
#endif
}
static int a_deserialize(Inst c, const unsigned char *b, size_t n, FState *s) {
#if FMI_VERSION == 2
    return CALL("DeSerializeFMUstate", fmi2DeSerializeFMUstate(c, (const fmi2Byte *)b, n, s));
#else
    return CALL("DeserializeFMUState", fmi3DeserializeFMUState(c, b, n, s));
#endif
}
static int a_dirder(Inst c, const unsigned *u, size_t nu, const unsigned *k, size_t nk,
                    const double *seed, double *sens) {
#if FMI_VERSION == 2
    return CALL("GetDirectionalDerivative", fmi2GetDirectionalDerivative(c, u, nu, k, nk, seed, sens));
#else
    return CALL("GetDirectionalDerivative",
                fmi3GetDirectionalDerivative(c, u, nu, k, nk, seed, nk, sens, nu));
#endif
}
#if FMI_VERSION == 3
static int a_adjder(Inst c, const unsigned *u, size_t nu, const unsigned *k, size_t nk,
                    const double *seed, double *sens) {
    return CALL("GetAdjointDerivative", fmi3GetAdjointDerivative(c, u, nu, k, nk, seed, nu, sens, nk));
}
#endif
static int a_get_states(Inst c, double *x, size_t n) {
    return CALL("GetContinuousStates", V(GetContinuousStates)(c, x, n));
}
static int a_set_states(Inst c, const double *x, size_t n) {
    return CALL("SetContinuousStates", V(SetContinuousStates)(c, x, n));
}
static int a_get_derivs(Inst c, double *x, size_t n) {
#if FMI_VERSION == 2
    return CALL("GetDerivatives", fmi2GetDerivatives(c, x, n));
#else
    return CALL("GetContinuousStateDerivatives", fmi3GetContinuousStateDerivatives(c, x, n));
#endif
}
static int a_get_indicators(Inst c, double *z, size_t n) {
    return CALL("GetEventIndicators", V(GetEventIndicators)(c, z, n));
}
static int a_get_nominals(Inst c, double *x, size_t n) {
    return CALL("GetNominalsOfContinuousStates", V(GetNominalsOfContinuousStates)(c, x, n));
}
static int a_set_time(Inst c, double t) { return CALL("SetTime", V(SetTime)(c, t)); }
static int a_enter_event(Inst c) { return CALL("EnterEventMode", V(EnterEventMode)(c)); }
static int a_enter_ct(Inst c) { return CALL("EnterContinuousTimeMode", V(EnterContinuousTimeMode)(c)); }
static int a_exit_init(Inst c) { return CALL("ExitInitializationMode", V(ExitInitializationMode)(c)); }
static int a_terminate(Inst c) { return CALL("Terminate", V(Terminate)(c)); }
static int a_reset(Inst c) { return CALL("Reset", V(Reset)(c)); }
static int a_setdebug(Inst c, int on, size_t n, const char *const *cats) {
#if FMI_VERSION == 2
    return CALL("SetDebugLogging", fmi2SetDebugLogging(c, on, n, cats));
#else
    return CALL("SetDebugLogging", fmi3SetDebugLogging(c, on, n, cats));
#endif
}
/* nulls: bit 0 = the event info / first out-pointer NULL, bit k = the k-th out-pointer NULL */
static int a_new_discrete(Inst c, int *needed, unsigned nulls) {
#if FMI_VERSION == 2
    fmi2EventInfo ei = {0};
    int r = CALL("NewDiscreteStates", fmi2NewDiscreteStates(c, nulls ? NULL : &ei));
    *needed = ei.newDiscreteStatesNeeded;
    return r;
#else
    fmi3Boolean b[5] = {0};
    fmi3Float64 next = 0;
    int r = CALL("UpdateDiscreteStates", fmi3UpdateDiscreteStates(
        c, (nulls & 1) ? NULL : &b[0], (nulls & 2) ? NULL : &b[1], (nulls & 4) ? NULL : &b[2],
        (nulls & 8) ? NULL : &b[3], (nulls & 16) ? NULL : &b[4], (nulls & 32) ? NULL : &next));
    *needed = b[0];
    return r;
#endif
}
static int a_completed(Inst c, unsigned nulls) {
#if FMI_VERSION == 2
    fmi2Boolean e = 0, t = 0;
    return CALL("CompletedIntegratorStep", fmi2CompletedIntegratorStep(
        c, fmi2False, (nulls & 1) ? NULL : &e, (nulls & 2) ? NULL : &t));
#else
    fmi3Boolean e = 0, t = 0;
    return CALL("CompletedIntegratorStep", fmi3CompletedIntegratorStep(
        c, fmi3False, (nulls & 1) ? NULL : &e, (nulls & 2) ? NULL : &t));
#endif
}
static int a_dostep(Inst c, double t, double dt, unsigned nulls) {
#if FMI_VERSION == 2
    (void)nulls;
    return CALL("DoStep", fmi2DoStep(c, t, dt, fmi2True));
#else
    fmi3Boolean a = 0, b = 0, e = 0;
    fmi3Float64 last = 0;
    return CALL("DoStep", fmi3DoStep(c, t, dt, fmi3True, (nulls & 1) ? NULL : &a,
                                     (nulls & 2) ? NULL : &b, (nulls & 4) ? NULL : &e,
                                     (nulls & 8) ? NULL : &last));
#endif
}
/* FMI 2: SetupExperiment then EnterInitializationMode are two calls; FMI 3: one */
static int a_enter_init(Inst c, int stopDefined, double start, double stop) {
#if FMI_VERSION == 2
    (void)stopDefined; (void)start; (void)stop;
    return CALL("EnterInitializationMode", fmi2EnterInitializationMode(c));
#else
    return CALL("EnterInitializationMode",
                fmi3EnterInitializationMode(c, fmi3False, 0.0, start, stopDefined, stop));
#endif
}

/* ---- the standards' tables ------------------------------------------------------------------ */
enum { S_INST, S_INIT, S_EVENT, S_CT, S_STEP, S_TERM, N_STATES_ };
static const char *STATE_NAME[] = {"Instantiated", "Initialization Mode", "Event Mode",
                                   "Continuous-Time Mode", "Step Mode", "Terminated"};
enum { A = 1, F = 0, U = 2 };   /* allowed, forbidden, not judged */
typedef enum {
    F_SETDEBUG, F_SETUP, F_ENTERINIT, F_EXITINIT, F_TERMINATE, F_RESET, F_GET, F_FMUSTATE,
    F_DIRDER, F_ADJDER, F_ENTEREVENT, F_NEWDISCRETE, F_ENTERCT, F_COMPLETED, F_SETTIME,
    F_SETSTATES, F_GETINDICATORS, F_GETSTATES, F_GETDERIVATIVES, F_GETNOMINALS, F_DOSTEP,
    F_NUMBEROF, N_FN
} Fn;

/* Is a call of fn allowed in state st of an instance of this interface type? */
static int table(Fn fn, int me, int st) {
#if FMI_VERSION == 2
    if (me) {   /* FMI 2.0.4 section 3.2.3, the table after "The allowed function calls in the
                 * respective states are summarized in the following table" */
        switch (fn) {
        case F_SETDEBUG: case F_RESET: case F_FMUSTATE:   /* x in instantiated ... terminated */
            return A;
        case F_SETUP: case F_ENTERINIT: return st == S_INST ? A : F;
        case F_EXITINIT: return st == S_INIT ? A : F;
        case F_TERMINATE: return st == S_EVENT || st == S_CT ? A : F;
        case F_GET:   /* Init: condition 2 (outputs, InitialUnknowns): judged per variable */
            return st == S_INST ? F : A;
        case F_DIRDER: return st == S_INST ? F : A;
        case F_ENTEREVENT: return st == S_EVENT || st == S_CT ? A : F;
        case F_NEWDISCRETE: case F_ENTERCT: return st == S_EVENT ? A : F;
        case F_COMPLETED: case F_SETSTATES: return st == S_CT ? A : F;
        case F_SETTIME:   /* Event Mode: condition 8, only for a pure discrete-time FMU */
            return st == S_CT ? A : F;
        case F_GETINDICATORS: case F_GETSTATES: case F_GETDERIVATIVES:   /* x from Initialization Mode
                                                                         * (2.0.1 bugfix note) */
            return st == S_INST ? F : A;
        case F_GETNOMINALS: return A;   /* x in instantiated too */
        case F_DOSTEP: case F_ADJDER: case F_NUMBEROF: return F;   /* no such ME call */
        default: return F;
        }
    }
    /* FMI 2.0.4 section 4.2.4, the co-simulation table (stepComplete = S_STEP) */
    switch (fn) {
    case F_SETDEBUG: case F_RESET: case F_FMUSTATE: return A;
    case F_SETUP: case F_ENTERINIT: return st == S_INST ? A : F;
    case F_EXITINIT: return st == S_INIT ? A : F;
    case F_TERMINATE: return st == S_STEP ? A : F;    /* stepComplete, stepFailed */
    case F_GET: return st == S_INST ? F : A;           /* Init: condition 2 */
    case F_DIRDER: return st == S_INST ? F : A;
    case F_DOSTEP: return st == S_STEP ? A : F;
    default: return F;   /* the model-exchange functions: "only available for Model Exchange" */
    }
#else
    (void)0;
    switch (fn) {
    case F_SETDEBUG: case F_RESET: case F_FMUSTATE:   /* 2.3.1 FMU State Settable: every state */
        return A;
    case F_SETUP: return F;
    case F_ENTERINIT: return st == S_INST ? A : F;    /* 2.3.2 */
    case F_EXITINIT: return st == S_INIT ? A : F;     /* 2.3.3 */
    case F_TERMINATE:   /* 2.3.4 Initialized: Event, Continuous-Time, Step Mode */
        return st == S_EVENT || st == S_CT || st == S_STEP ? A : F;
    case F_GET:   /* 2.3.3, 2.3.5, 3.2.1, 4.2.1, 2.3.8; Instantiated: see the allowances */
        return st == S_INST ? U : A;
    case F_DIRDER: case F_ADJDER:   /* 2.3.3, 2.3.5, 3.2.1, 4.2.1, 2.3.8 */
        return st == S_INST ? F : A;
    case F_ENTEREVENT:   /* ME 3.2.1; CS 4.2.1 only with eventModeUsed (we pass false) */
        return me && st == S_CT ? A : F;
    case F_NEWDISCRETE: case F_ENTERCT: return me && st == S_EVENT ? A : F;   /* 2.3.5 */
    case F_COMPLETED: case F_SETTIME: case F_SETSTATES: return me && st == S_CT ? A : F;  /* 3.2.1 */
    case F_GETINDICATORS: case F_GETSTATES: case F_GETDERIVATIVES:   /* 2.3.3, 2.3.5, 3.2.1, 2.3.8 */
        return me && st != S_INST && st != S_STEP ? A : F;
    case F_GETNOMINALS:   /* 2.3.3, 2.3.4 (Initialized), 2.3.8: ME only */
        return me && st != S_INST && st != S_STEP ? A : F;
    case F_NUMBEROF:   /* 2.3.2 and 2.3.5 only ("This function can only be called in ME") */
        return me && (st == S_INST || st == S_EVENT) ? A : F;
    case F_DOSTEP: return !me && st == S_STEP ? A : F;   /* 4.2.1 */
    default: return F;
    }
#endif
}

/* May variable v be set in state st? A, F or U (the deliberate allowance) */
static int may_set(const CmVar *v, int me, int st) {
    int nonconst = v->variability != 'k';
    int input = v->causality == 'i';
    int tunable = v->causality == 'p' && v->variability == 't';
    int state = me && is_state(v->vr);
#if FMI_VERSION == 2
    switch (st) {
    case S_INST:   /* condition 1: variability != constant and initial exact or approx */
        if (input) return U;   /* the deliberate allowance: fmpy sets input starts here */
        return nonconst && (v->initial == 'e' || v->initial == 'a') ? A : F;
    case S_INIT:   /* condition 3: variability != constant and initial exact, or an input */
        return (nonconst && v->initial == 'e') || input ? A : F;
    case S_EVENT: case S_STEP:   /* condition 4 (ME) / 6 (CS): input, or tunable parameter */
        return input || tunable ? A : F;
    case S_CT:   /* condition 5: continuous input, or a continuous-time state (SetReal only) */
        return (input && v->variability == 'c') || (state && v->type == 'R') ? A : F;
    default: return F;   /* terminated: blank */
    }
#else
    switch (st) {
    case S_INST:   /* 2.3.2: variability != constant and initial exact or approx */
        return nonconst && (v->initial == 'e' || v->initial == 'a') ? A : F;
    case S_INIT:   /* 2.3.3: variability != constant and initial exact */
        return nonconst && v->initial == 'e' ? A : F;
    case S_EVENT:   /* 2.3.5: input, tunable parameter, and in ME continuous-time states with
                     * reinit = false (the default: our modelDescriptions give no reinit) */
        return input || tunable || state ? A : F;
    case S_CT:   /* 3.2.1: continuous input, continuous-time states */
        return (input && v->variability == 'c') || state ? A : F;
    case S_STEP:   /* 4.2.1: input, or tunable parameter */
        return input || tunable ? A : F;
    default: return F;   /* 2.3.8 Terminated lists no SetXXX */
    }
#endif
}

/* ---- the host's view of one instance -------------------------------------------------------- */
typedef struct {
    Inst c;
    int me, st;
    double t, start;
    int stopDefined;
    double stop;
    int clean;        /* given only valid values since instantiation or reset */
    int configured;   /* a Boolean parameter set away from its start: a combination the FMU
                       * may refuse at Enter/ExitInitializationMode (with a reason) */
    int setup;        /* FMI 2: SetupExperiment called */
    double ev_time;   /* ME: time of the last EnterEventMode */
} Host;

static int past(const Host *h, double t) {
    return h->stopDefined && t > h->stop + 1e-9 * fmax(1.0, fabs(h->stop));
}

/* every value a host can observe, with the status of each read */
typedef struct {
    int n;
    double v[4 * MAXV + 16];
    int status[8];
} Obs;

static void observe(Host *h, Obs *o) {
    memset(o, 0, sizeof *o);
    int k = 0;
    if (table(F_GET, h->me, h->st) == A) {
        o->status[0] = a_get_real(h->c, reals, (size_t)n_reals, &o->v[k]);
        k += n_reals;
        int b[MAXV] = {0};
        o->status[1] = a_get_bool(h->c, bools, (size_t)n_bools, b);
        for (int i = 0; i < n_bools; i++) o->v[k++] = b[i];
    } else {   /* Instantiated: the serialized FMU state's bytes (a hash of them) */
        FState s = NULL;
        size_t n = 0;
        o->status[0] = a_get_state(h->c, &s);
        if (o->status[0] < 3 && a_ser_size(h->c, s, &n) < 3 && n > 0 && n < 1u << 24) {
            unsigned char *b = malloc(n);
            a_serialize(h->c, s, b, n);
            uint64_t hash = 1469598103934665603ull;
            for (size_t i = 0; i < n; i++) hash = (hash ^ b[i]) * 1099511628211ull;
            memcpy(&o->v[k++], &hash, sizeof hash);
            free(b);
        }
        if (s) a_free_state(h->c, &s);
    }
    if (h->me && CM_N_STATES > 0) {
        if (table(F_GETSTATES, 1, h->st) == A) {
            o->status[2] = a_get_states(h->c, &o->v[k], CM_N_STATES);
            k += CM_N_STATES;
        }
        if (table(F_GETDERIVATIVES, 1, h->st) == A) {
            o->status[3] = a_get_derivs(h->c, &o->v[k], CM_N_STATES);
            k += CM_N_STATES;
        }
        if (CM_N_INDICATORS > 0 && table(F_GETINDICATORS, 1, h->st) == A) {
            o->status[4] = a_get_indicators(h->c, &o->v[k], CM_N_INDICATORS);
            k += CM_N_INDICATORS;
        }
    }
    o->n = k;
}
static int same_obs(const Obs *a, const Obs *b, int *where) {
    if (memcmp(a->status, b->status, sizeof a->status)) { *where = -1; return 0; }
    if (a->n != b->n) { *where = -2; return 0; }
    for (int i = 0; i < a->n; i++)
        if (memcmp(&a->v[i], &b->v[i], sizeof(double))) { *where = i; return 0; }
    return 1;
}

/* After a call answered Error: logged (end() checks), instance unchanged (before: snapshot). */
static void judge_error_unchanged(Host *h, const Obs *before, const char *what) {
    Obs after;
    observe(h, &after);
    int where;
    if (!same_obs(before, &after, &where))
        FIND(changed, "%s: an Error changed observable %d in %s", what, where, STATE_NAME[h->st]);
}

/* judge a call's status against the table: allowed 1 = A, 0 = F, 2 = U */
static void judge(Host *h, int allowed, int status, int valid, const char *what) {
    if (allowed == F && status < 3)
        FIND(forbidden, "%s answered %d in %s (%s)", what, status, STATE_NAME[h->st],
             h->me ? "ME" : "CS");
    if (h->configured && h->st <= S_INIT) valid = 0;   /* the Booleans not yet accepted */
    if (allowed == A && valid && h->clean && status >= 3) {
        /* a step the model refuses by its documented rule: the Zeno rule of the unilateral
         * contacts (a chattering contact), named in the logged reason (docs/native_fmu.md).
         * The standards oblige no FMU to compute every step: Error is "the FMU encountered an
         * error" and Discard a step not fully computed (FMI 2.0.4 section 2.1.3, fmi2DoStep in
         * 4.2.2; FMI 3.0.2 section 2.2.3). Counted apart (zeno_refused), not a finding; still
         * held to "unlogged" and "changed" */
        if (!strcmp(what, "DoStep") && strstr(last_message, "the Zeno rule of plate3dof.unilateral")
            && strstr(last_message, "chattering contact"))
            n_zeno_refused++;
        else
            FIND(refused, "%s refused in %s (%s)", what, STATE_NAME[h->st], h->me ? "ME" : "CS");
    }
}

static void check_finite(const double *v, size_t n, const char *what, int status) {
    if (status != 0) return;   /* a Warning may carry a non-finite value and say why */
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) { FIND(nonfinite, "%s[%zu] = %g with OK", what, i, v[i]); return; }
}

/* ---- values ---------------------------------------------------------------------------------- */
static double typical(const CmVar *v) {   /* a valid value for an input */
    double s = isnan(v->start) ? 0.0 : v->start;
    double scale = fmax(0.1 * fabs(s), 0.01);
    if (chance(0.2)) scale *= 5;
    return s + scale * (2 * uniform() - 1);
}
static double hostile(void) {
    static const double H[] = {NAN, INFINITY, -INFINITY, 1e308, -1e308, 0.0, -1.0, 1e-320, 1e20};
    return H[below(sizeof H / sizeof H[0])];
}

static Host *host_new(Host *h, int me) {
    memset(h, 0, sizeof *h);
    h->me = me;
    h->c = a_instantiate(me, "contract", CM_TOKEN);
    h->st = S_INST;
    h->clean = 1;
    h->start = CM_START_TIME;
    h->t = CM_START_TIME;
    h->ev_time = -INFINITY;
    return h->c ? h : NULL;
}

/* ---- the oracles beyond the table ------------------------------------------------------------ */

/* read unknowns u[] (GetReal) */
static int read_unknowns(Host *h, const unsigned *u, int nu, double *f) {
    return a_get_real(h->c, u, (size_t)nu, f);
}

/* set one known (an input/parameter by SetReal, or state index si by SetContinuousStates) */
static int set_known(Host *h, unsigned vr, int si, const double *x0, double value) {
    if (si >= 0) {
        double x[CM_N_STATES + 1];
        memcpy(x, x0, sizeof(double) * CM_N_STATES);
        x[si] = value;
        return a_set_states(h->c, x, CM_N_STATES);
    }
    return a_set_real(h->c, &vr, 1, &value);
}

static double seen_derivative[MAXV][MAXV];   /* |d unknown / d known| at most, this run */

/* Directional derivatives of the unknowns the standard defines in this mode against central
 * differences (FMI 2.0.4 section 2.1.9, FMI 3.0.2 section 2.2.11). */
static void check_derivatives(Host *h) {
    unsigned u[MAXV + CM_N_STATES + 1], knowns[MAXV];
    int nu = 0, nk = 0, kstate[MAXV];
    if (!h->clean || past(h, h->t)) return;
    if (h->st == S_INIT) {   /* InitialUnknowns w.r.t. inputs and initial = exact parameters */
        for (int i = 0; i < n_real_initial; i++) u[nu++] = real_initial[i];
        for (int i = 0; i < n_inputs; i++) { kstate[nk] = -1; knowns[nk++] = inputs[i]; }
        for (int i = 0; i < n_params; i++) { kstate[nk] = -1; knowns[nk++] = params[i]; }
    } else if (!h->me && h->st == S_STEP) {   /* outputs w.r.t. inputs */
        for (int i = 0; i < n_real_outputs; i++) u[nu++] = real_outputs[i];
        for (int i = 0; i < n_inputs; i++) { kstate[nk] = -1; knowns[nk++] = inputs[i]; }
    } else if (h->me && (h->st == S_CT || h->st == S_EVENT)) {
        /* FMI 2.0.4 2.1.9: the state derivatives and the continuous Real outputs, in Event
         * Mode also the discrete ones */
        for (int i = 0; i < CM_N_STATES; i++) u[nu++] = CM_DERIV_VR[i];
        for (int i = 0; i < n_real_outputs; i++)
            if (h->st == S_EVENT || var_of(real_outputs[i])->variability == 'c')
                u[nu++] = real_outputs[i];
        for (int i = 0; i < n_inputs; i++) { kstate[nk] = -1; knowns[nk++] = inputs[i]; }
        if (h->st == S_CT)   /* the states: set by SetContinuousStates in Continuous-Time Mode */
            for (int i = 0; i < CM_N_STATES; i++) { kstate[nk] = i; knowns[nk++] = CM_STATE_VR[i]; }
    } else {
        return;
    }
    if (nk == 0 || nu == 0) return;
    int j = (int)below((unsigned)nk);
    unsigned k = knowns[j];
    int si = kstate[j];
    double x0s[CM_N_STATES + 1] = {0}, x0;
    if (si >= 0) {
        if (a_get_states(h->c, x0s, CM_N_STATES) >= 3) return;
        x0 = x0s[si];
    } else if (a_get_real(h->c, &k, 1, &x0) >= 3) {
        return;
    }
    double f0[MAXV + 8], fp[MAXV + 8], fm[MAXV + 8], fr[MAXV + 8], d[MAXV + 8];
    double fp2[MAXV + 8], fm2[MAXV + 8];
    if (read_unknowns(h, u, nu, f0) >= 3) return;
    double hx = 1e-6 * fmax(1.0, fabs(x0));
    int rp = set_known(h, k, si, x0s, x0 + hx);
    int gp = rp < 3 ? read_unknowns(h, u, nu, fp) : 3;
    int rm = set_known(h, k, si, x0s, x0 - hx);
    int gm = rm < 3 ? read_unknowns(h, u, nu, fm) : 3;
    /* and at half the step: twice the difference of the two central differences bounds their
     * truncation error (a nonlinear law such as a stiff contact's) and their rounding noise
     * (which doubles at half the step) */
    if (set_known(h, k, si, x0s, x0 + hx / 2) >= 3 || read_unknowns(h, u, nu, fp2) >= 3) gp = 3;
    if (set_known(h, k, si, x0s, x0 - hx / 2) >= 3 || read_unknowns(h, u, nu, fm2) >= 3) gm = 3;
    set_known(h, k, si, x0s, x0);
    read_unknowns(h, u, nu, fr);
    if (rp >= 3 || rm >= 3 || gp >= 3 || gm >= 3) return;   /* e.g. a parameter at its bound */
    double seed = 1.0;
    int r = a_dirder(h->c, u, (size_t)nu, &k, 1, &seed, d);
    int refused[MAXV + 8] = {0};
    if (r >= 3 && h->configured && h->st <= S_INIT) return;   /* may be the Booleans' refusal */
    if (r >= 3) {   /* which unknowns: one by one, the others judged all the same */
        int first = 1, param = var_of(k)->causality == 'p';
        for (int i = 0; i < nu; i++) {
            if (a_dirder(h->c, &u[i], 1, &k, 1, &seed, &d[i]) < 3) continue;
            refused[i] = 1;
            if (first) {   /* w.r.t. a parameter (Initialization Mode): counted apart */
                if (param) FIND(dirder_refused_param, "d%s/d%s refused in %s (%s)",
                                var_of(u[i])->name, var_of(k)->name, STATE_NAME[h->st],
                                h->me ? "ME" : "CS");
                else FIND(dirder_refused, "d%s/d%s refused in %s (%s)", var_of(u[i])->name,
                          var_of(k)->name, STATE_NAME[h->st], h->me ? "ME" : "CS");
            }
            first = 0;
        }
        if (first) FIND(dirder_refused, "d(all)/d%s refused, each alone answered", var_of(k)->name);
    }
    n_fd_checks++;
    double s[MAXV + 8], expect = 0, expect_tol = 0;
    int use_adj = 0;
    for (int i = 0; i < nu; i++) {
        double fmax_ = fmax(fabs(f0[i]), fmax(fabs(fp[i]), fabs(fm[i])));
        double c1 = (fp[i] - fm[i]) / (2 * hx), c = (fp2[i] - fm2[i]) / hx;
        double dp = (fp[i] - f0[i]) / hx, dm = (f0[i] - fm[i]) / hx;
        /* rounding of the differences, and an absolute floor for unknowns that are 0 up to
         * rounding (a difference of 1e-21 is no derivative) */
        double noise = 2e3 * DBL_EPSILON * fmax_ / hx + 1e-12;
        /* and 1e-9 of the largest this derivative has been in the run: an unknown computed
         * from large cancelling terms is 0 only to their rounding */
        double *big = &seen_derivative[u[i] % MAXV][k % MAXV];
        *big = fmax(*big, fmax(fabs(d[i]), fabs(c)));
        double tol = 1e-6 * (fabs(d[i]) + fabs(c)) + noise + 2 * fabs(c1 - c) + 1e-9 * *big;
        double tol_k = 1e-5 * (fabs(dp) + fabs(dm)) + noise;
        s[i] = 0;
        if (refused[i]) continue;
        if (!isfinite(d[i])) { FIND(nonfinite, "directional derivative %s", var_of(u[i])->name); continue; }
        if (fabs(dp - dm) > tol_k) {   /* a kink between x0 - h and x0 + h */
            if (fabs(d[i] - dp) <= tol || fabs(d[i] - dm) <= tol) n_fd_kinks_matched++;
            else n_fd_kinks_skipped++;
            continue;
        }
        if (fabs(d[i] - c) > tol)
            FIND(dirder, "d%s/d%s = %.10g, central differences %.10g (%s, %s, t = %g, %s = %.10g, "
                 "%s = %.10g)", var_of(u[i])->name, var_of(k)->name, d[i], c, STATE_NAME[h->st],
                 h->me ? "ME" : "CS", h->t, var_of(u[i])->name, f0[i], var_of(k)->name, x0);
        s[i] = (double)((int)below(3) - 1);
        expect += s[i] * c;
        expect_tol += fabs(s[i]) * tol;
        use_adj |= s[i] != 0;
    }
#if FMI_VERSION == 3
    if (use_adj && r < 3) {
        double a = NAN;
        r = a_adjder(h->c, u, (size_t)nu, &k, 1, s, &a);
        n_adjoint_checks++;
        if (r >= 3) FIND(dirder_refused, "adjoint w.r.t. %s refused in %s", var_of(k)->name, STATE_NAME[h->st]);
        else if (!(fabs(a - expect) <= expect_tol + 1e-12 * fabs(expect)))
            FIND(adjoint, "adjoint w.r.t. %s = %.10g, finite differences %.10g (%s)", var_of(k)->name,
                 a, expect, STATE_NAME[h->st]);
    }
#else
    (void)use_adj; (void)expect; (void)expect_tol;
#endif
}

/* the derivative variables (GetReal) equal GetDerivatives: one value, not two computations */
static void check_derivative_reads(Host *h) {
    if (!h->me || CM_N_STATES == 0 || table(F_GETDERIVATIVES, 1, h->st) != A) return;
    double a[CM_N_STATES + 1], b[CM_N_STATES + 1];
    int ra = a_get_derivs(h->c, a, CM_N_STATES);
    int rb = a_get_real(h->c, CM_DERIV_VR, CM_N_STATES, b);
    if (ra == 0 && rb == 0)   /* (a Warning says the values are not to be used) */
        for (int i = 0; i < CM_N_STATES; i++)
            if (memcmp(&a[i], &b[i], sizeof a[i])) {
                FIND(deriv_mismatch, "GetDerivatives[%d] = %.17g, GetReal(%s) = %.17g (%s)", i, a[i],
                     var_of(CM_DERIV_VR[i])->name, b[i], STATE_NAME[h->st]);
                return;
            }
}

/* the ramp of input i at tau into the step: x + dx tau + ddx tau^2 / 2, ddx the rate of the
 * input dx where dx is itself a ramped input (the wheelsets' r, dr, ddr of issue 27) */
static double ramp_at(const double *x, const double *dx, int i, double tau) {
    double v = x[i] + dx[i] * tau;
    for (int j = 0; j < CM_N_RAMPS; j++)
        if (CM_RAMP_VALUE[j] == CM_RAMP_RATE[i]) v += dx[j] * (tau * tau / 2);
    return v;
}

/* co-simulation: one step against two half steps from the same state. Over a step the FMU
 * holds each input x with a rate input dx as x + dx (t - t_k) (docs/native_fmu.md; plus
 * ddx (t - t_k)^2 / 2 where dx has a rate ddx itself); the host continues that ramp at the
 * half step, the other inputs held, and, since the outputs are those just after the inputs of
 * the communication point acted, sets the ramp's end in both paths before it reads them. */
static void check_split(Host *h) {
    if (h->me || h->st != S_STEP || !h->clean) return;
    double dt = pow(10.0, -4 + 3 * uniform());
    double dt0 = pow(10.0, -4 + 2 * uniform());
    if (past(h, h->t + dt0 + dt)) return;
    double x[CM_N_RAMPS + 1], dx[CM_N_RAMPS + 1];
    if (CM_N_RAMPS > 0 && (a_get_real(h->c, CM_RAMP_VALUE, CM_N_RAMPS, x) >= 3 ||
                           a_get_real(h->c, CM_RAMP_RATE, CM_N_RAMPS, dx) >= 3)) return;
    /* a first step, after which the inputs continue its ramp: no jump at the split's start (a
     * jump's impulse is step-size dependent by design where it is spread over the step) */
    if (a_dostep(h->c, h->t, dt0, 0) >= 3) { n_split_skipped++; h->clean = 0; return; }
    h->t += dt0;
    double x0[CM_N_RAMPS + 1];
    for (int i = 0; i < CM_N_RAMPS; i++) x0[i] = ramp_at(x, dx, i, dt0);
    for (int i = 0; i < CM_N_RAMPS; i++) x[i] = x0[i];
    for (int i = 0; i < CM_N_RAMPS; i++)   /* the rates as set now */
        for (int j = 0; j < CM_N_RAMPS; j++)
            if (CM_RAMP_VALUE[j] == CM_RAMP_RATE[i]) dx[i] = x[j];
    if (CM_N_RAMPS > 0 && a_set_real(h->c, CM_RAMP_VALUE, CM_N_RAMPS, x) >= 3) return;
    FState s = NULL;
    if (a_get_state(h->c, &s) >= 3) return;
    double t = h->t, a[MAXV], b[MAXV], o[MAXV];
    int r0 = a_get_real(h->c, real_outputs, (size_t)n_real_outputs, o);
    int d0[MAXV], d1[MAXV];
    if (n_bools) a_get_bool(h->c, bools, (size_t)n_bools, d0);
    double xe[CM_N_RAMPS + 1], xm[CM_N_RAMPS + 1];
    for (int i = 0; i < CM_N_RAMPS; i++) { xm[i] = ramp_at(x, dx, i, dt / 2); xe[i] = ramp_at(x, dx, i, dt); }
    int r1 = a_dostep(h->c, t, dt, 0);
    if (r1 < 3 && CM_N_RAMPS > 0) r1 = a_set_real(h->c, CM_RAMP_VALUE, CM_N_RAMPS, xe);
    int r2 = r1 < 3 ? a_get_real(h->c, real_outputs, (size_t)n_real_outputs, a) : 3;
    a_set_state(h->c, s);
    int r3 = a_dostep(h->c, t, dt / 2, 0);
    int r4 = r3 < 3 && CM_N_RAMPS > 0 ? a_set_real(h->c, CM_RAMP_VALUE, CM_N_RAMPS, xm) : r3;
    r4 = r4 < 3 ? a_dostep(h->c, t + dt / 2, dt / 2, 0) : 3;
    if (r4 < 3 && CM_N_RAMPS > 0) r4 = a_set_real(h->c, CM_RAMP_VALUE, CM_N_RAMPS, xe);
    int r5 = r4 < 3 ? a_get_real(h->c, real_outputs, (size_t)n_real_outputs, b) : 3;
    /* an event inside the step (a Boolean output such as a contact flag changed): the event
     * is located numerically, so the bound is loose there (1e-6 of the magnitude) */
    int event = 0;
    if (n_bools && r5 < 3 && a_get_bool(h->c, bools, (size_t)n_bools, d1) < 3)
        event = memcmp(d0, d1, sizeof(int) * (size_t)n_bools) != 0;
    /* plus the resolution of the time itself: t + dt/2 is a rounded sum, the half steps are
     * a few eps |t| off dt/2 */
    double tol = (event ? fmax(split_tol, 1e-6) : split_tol) + 8 * DBL_EPSILON * fabs(t) / dt;
    a_free_state(h->c, &s);
    h->t = t + dt;
    if (r0 >= 3 || r1 >= 3 || r2 >= 3 || r3 >= 3 || r4 >= 3 || r5 >= 3) {
        n_split_skipped++;
        h->clean = 0;   /* wherever it ended: this instance is no longer judged */
        return;
    }
    n_splits++;
    /* relative to each output's magnitude in this run (so that an output passing through 0
     * is judged on its own scale, not on its value at that instant) */
    static double seen[MAXV];
    for (int i = 0; i < n_real_outputs; i++) {
        seen[i] = fmax(seen[i], fmax(fmax(fabs(a[i]), fabs(b[i])), fabs(o[i])));
        double scale = isfinite(seen[i]) ? seen[i] : fmax(fabs(a[i]), fabs(b[i]));
        if (fabs(a[i] - b[i]) > tol * scale + 1e-14) {
            FIND(split, "%s: one step %.17g, two half steps %.17g (dt %g, t %g%s)",
                 var_of(real_outputs[i])->name, a[i], b[i], dt, t, event ? ", an event" : "");
            return;
        }
    }
}

/* FMU states: restored in the same instance, in a fresh instance of the same type; refused
 * across types and when tampered with */
static void check_states(Host *h) {
    if (table(F_GET, h->me, h->st) != A) return;
    Obs o1, o2;
    FState s = NULL;
    observe(h, &o1);
    if (a_get_state(h->c, &s) >= 3) { if (h->clean) FIND(refused, "GetFMUstate"); return; }
    size_t n = 0;
    if (a_ser_size(h->c, s, &n) >= 3 || n == 0 || n > (1u << 24)) { a_free_state(h->c, &s); return; }
    unsigned char *bytes = malloc(n), *bad = malloc(n);
    if (a_serialize(h->c, s, bytes, n) >= 3) goto out;
    /* move the instance on a little, then restore */
    if (!h->me && h->st == S_STEP && !past(h, h->t + 1e-3)) a_dostep(h->c, h->t, 1e-3, 0);
    if (h->me && h->st == S_CT) { double t = h->t + 1e-3; if (!past(h, t)) a_set_time(h->c, t); }
    if (a_set_state(h->c, s) < 3) {
        observe(h, &o2);
        int where;
        n_roundtrips++;
        if (!same_obs(&o1, &o2, &where))
            FIND(roundtrip, "SetFMUstate in the same instance: observable %d differs", where);
    } else if (h->clean) {
        FIND(refused, "SetFMUstate of the instance's own state");
    }
    /* a fresh instance of the same type */
    Host other;
    if (host_new(&other, h->me)) {
        FState s2 = NULL;
        n_deserialized++;
        if (a_deserialize(other.c, bytes, n, &s2) < 3 && a_set_state(other.c, s2) < 3) {
            other.st = h->st;
            observe(&other, &o2);
            int where;
            if (!same_obs(&o1, &o2, &where))
                FIND(roundtrip, "a state deserialized into a fresh instance: observable %d differs", where);
        } else if (h->clean) {
            FIND(refused, "a state deserialized into a fresh instance of the same type");
        }
        if (s2) a_free_state(other.c, &s2);
        /* one byte changed: refused */
        memcpy(bad, bytes, n);
        size_t pos = chance(0.5) ? below((unsigned)(n < 128 ? n : 128)) : below((unsigned)n);
        bad[pos] ^= chance(0.5) ? (unsigned char)(1u << below(8)) : (unsigned char)(1 + below(255));
        s2 = NULL;
        other.st = S_INST;
        Obs b1;
        observe(&other, &b1);
        int r = a_deserialize(other.c, bad, n, &s2);
        if (r < 3) {
            r = a_set_state(other.c, s2);
            if (r < 3) FIND(tampered_accepted, "byte %zu of %zu changed, accepted", pos, n);
            if (s2) a_free_state(other.c, &s2);
        } else {
            n_tampered_refused++;
            judge_error_unchanged(&other, &b1, "DeserializeFMUstate (tampered)");
        }
        a_free(other.c);
    }
    /* once per interface type and run: each of the first 256 bytes and 256 others, one bit
     * flipped (bit 0 and bit 7), deserialized into a fresh instance of the same type and of
     * the other: every one refused (a checksum over header and body catches them all) */
    static int swept[2];
    if (!swept[h->me]) {
        swept[h->me] = 1;
        for (int type = 0; type < 1 + CM_HAS_ME; type++) {
            Host y;
            int me = type ? !h->me : h->me;
            if (!host_new(&y, me)) continue;
            for (size_t i = 0; i < 512 && i < 2 * n; i++) {
                size_t pos = i < 256 ? i : below((unsigned)n);
                if (pos >= n) continue;
                for (int bit = 0; bit < 8; bit += 7) {
                    memcpy(bad, bytes, n);
                    bad[pos] ^= (unsigned char)(1u << bit);
                    FState s4 = NULL;
                    n_bytes_swept++;
                    int r = a_deserialize(y.c, bad, n, &s4);
                    if (r < 3) {
                        r = a_set_state(y.c, s4);
                        if (r < 3) {
                            if (type) FIND(cross_type, "a %s state with bit %d of byte %zu flipped, "
                                           "set in a %s instance", h->me ? "ME" : "CS", bit, pos,
                                           me ? "ME" : "CS");
                            else FIND(tampered_accepted, "bit %d of byte %zu of %zu flipped, "
                                      "accepted", bit, pos, n);
                            a_free(y.c);   /* it holds that state now (and s4 is gone with it) */
                            s4 = NULL;
                            if (!host_new(&y, me)) { y.c = NULL; break; }
                        }
                        if (s4 && y.c) a_free_state(y.c, &s4);
                    }
                }
                if (!y.c) break;
            }
            if (y.c) a_free(y.c);
        }
    }
    /* the other interface type: the pointer and the bytes refused */
    if (CM_HAS_ME) {
        Host x;
        if (host_new(&x, !h->me)) {
            Obs b1;
            observe(&x, &b1);
            int r = a_set_state(x.c, s);
            if (r < 3) FIND(cross_type, "SetFMUstate of a %s state in a %s instance accepted",
                            h->me ? "ME" : "CS", h->me ? "CS" : "ME");
            else n_cross_type_refused++, judge_error_unchanged(&x, &b1, "SetFMUstate (other type)");
            FState s3 = NULL;
            memcpy(bad, bytes, n);
            if (chance(0.5)) {   /* and with one byte changed */
                size_t pos = below((unsigned)(n < 128 ? n : 128));
                bad[pos] ^= (unsigned char)(1u << below(8));
            }
            r = a_deserialize(x.c, bad, n, &s3);
            if (r < 3) {
                r = a_set_state(x.c, s3);
                if (r < 3) FIND(cross_type, "a serialized %s state deserialized and set in a %s "
                                "instance", h->me ? "ME" : "CS", h->me ? "CS" : "ME");
                if (s3) a_free_state(x.c, &s3);
            } else {
                n_cross_type_refused++;
            }
            a_free(x.c);
        }
    }
out:
    free(bytes);
    free(bad);
    a_free_state(h->c, &s);
}

/* ---- NULL arguments --------------------------------------------------------------------------- */
static void null_call(Host *h, int only) {
    Obs before;
    observe(h, &before);
    unsigned vr[2] = {reals[0], reals[n_reals > 1 ? 1 : 0]};
    double v[2] = {0, 0}, big[MAXV + 8];
    int iv[2] = {0, 0};
    int r = 0, fn_allowed = A, zero = 0, out_pointer = 0;
    const char *what = "";
    unsigned which = only >= 0 ? (unsigned)only : below(20);
    n_null_checks++;
    switch (which) {
    case 0: what = "GetReal(vr = NULL)"; fn_allowed = table(F_GET, h->me, h->st);
        r = a_get_real(h->c, NULL, 2, v); break;
    case 1: what = "GetReal(value = NULL)"; fn_allowed = table(F_GET, h->me, h->st);
        r = a_get_real(h->c, vr, 2, NULL); break;
    case 2: what = "SetReal(vr = NULL)"; fn_allowed = F; r = a_set_real(h->c, NULL, 2, v); break;
    case 3: what = "SetReal(value = NULL)"; fn_allowed = F; r = a_set_real(h->c, vr, 2, NULL); break;
    case 4: what = "GetBoolean(value = NULL)"; fn_allowed = table(F_GET, h->me, h->st);
        if (n_bools == 0) return;
        r = a_get_bool(h->c, bools, 1, NULL); break;
    case 5: what = "SetBoolean(vr = NULL)"; fn_allowed = F; r = a_set_bool(h->c, NULL, 1, iv); break;
    case 6: case 7: case 8: case 9: {
        const char *names[] = {"unknowns", "knowns", "seed", "sensitivity"};
        static char buf[80];
        snprintf(buf, sizeof buf, "GetDirectionalDerivative(%s = NULL)", names[which - 6]);
        what = buf;
        fn_allowed = table(F_DIRDER, h->me, h->st);
        unsigned uu = real_outputs[0], kk = n_inputs ? inputs[0] : reals[0];
        double seed = 1, sens = 0;
        r = a_dirder(h->c, which == 6 ? NULL : &uu, 1, which == 7 ? NULL : &kk, 1,
                     which == 8 ? NULL : &seed, which == 9 ? NULL : &sens);
        break;
    }
    case 10: {   /* n = 0 with NULL arrays: allowed */
        zero = 1;
        what = "GetReal(NULL, 0, NULL)";
        fn_allowed = table(F_GET, h->me, h->st);
        r = a_get_real(h->c, NULL, 0, NULL);
        break;
    }
    case 11: {
        zero = 1;
        what = "GetDirectionalDerivative(n = 0, NULL arrays)";
        fn_allowed = table(F_DIRDER, h->me, h->st);
        r = a_dirder(h->c, NULL, 0, NULL, 0, NULL, NULL);
        break;
    }
    case 12:
#if FMI_VERSION == 3
    {
        zero = 1;
        what = "GetAdjointDerivative(n = 0, NULL arrays)";
        fn_allowed = table(F_ADJDER, h->me, h->st);
        r = a_adjder(h->c, NULL, 0, NULL, 0, NULL, NULL);
        break;
    }
#else
        zero = 1;
        what = "SetReal(NULL, 0, NULL)";
        fn_allowed = U;   /* SetReal with nothing to set: not judged (no variable condition) */
        r = a_set_real(h->c, NULL, 0, NULL);
        break;
#endif
    case 13: what = "SetDebugLogging(categories = NULL, n = 1)"; fn_allowed = F;
        r = a_setdebug(h->c, 1, 1, NULL); break;
    case 14: case 15: case 16: case 17: {   /* the ME arrays */
        if (!h->me) return;
        size_t n = which == 16 ? CM_N_INDICATORS : CM_N_STATES;
        if (n == 0) return;
        fn_allowed = F;
        if (which == 14) { what = "GetContinuousStates(NULL)"; r = a_get_states(h->c, NULL, n); }
        if (which == 15) { what = "GetDerivatives(NULL)"; r = a_get_derivs(h->c, NULL, n); }
        if (which == 16) { what = "GetEventIndicators(NULL)"; r = a_get_indicators(h->c, NULL, n); }
        if (which == 17) {
            if (chance(0.5)) { what = "SetContinuousStates(NULL)"; r = a_set_states(h->c, NULL, n); }
            else { what = "GetNominalsOfContinuousStates(NULL)"; r = a_get_nominals(h->c, NULL, n); }
        }
        break;
    }
    case 18: {   /* out-pointers: FMI 3.0.2 section 2.2.1, "FMI function arguments must not be
                  * NULL, unless explicitly allowed"; none is allowed here, so a defensive FMU
                  * refuses (model.h: logged, unchanged); FMI 2 the same (eventInfo) */
        int needed = 0;
        out_pointer = 1;
        if (h->me && h->st == S_EVENT) {
            unsigned nulls = FMI_VERSION == 2 ? 1u : (1u << below(6));
            what = FMI_VERSION == 2 ? "NewDiscreteStates(eventInfo = NULL)" :
                   "UpdateDiscreteStates(an out-pointer NULL)";
            r = a_new_discrete(h->c, &needed, nulls);
        } else if (h->me && h->st == S_CT) {
            what = "CompletedIntegratorStep(an out-pointer NULL)";
            r = a_completed(h->c, 1u << below(2));
        } else if (!h->me && h->st == S_STEP && FMI_VERSION == 3) {
            what = "DoStep(an out-pointer NULL)";
            if (past(h, h->t + 1e-3)) return;
            r = a_dostep(h->c, h->t, 1e-3, 1u << below(4));
            if (r < 3) h->t += 1e-3;
        } else {
            what = "GetFMUstate(NULL)";
            r = a_get_state(h->c, NULL);
        }
        break;
    }
    default: {
        FState s = NULL;
        size_t n = 0;
        fn_allowed = F;
        if (a_get_state(h->c, &s) >= 3) return;
        unsigned w = below(4);
        out_pointer = w == 0 || w == 3;
        if (w == 0) { what = "SerializedFMUstateSize(size = NULL)"; r = a_ser_size(h->c, s, NULL); }
        if (w == 1) { what = "SerializeFMUstate(bytes = NULL)"; r = a_serialize(h->c, s, NULL, 64); }
        if (w == 2) { what = "DeSerializeFMUstate(bytes = NULL)"; FState t = NULL;
            r = a_deserialize(h->c, NULL, 64, &t); if (r < 3 && t) a_free_state(h->c, &t); }
        if (w == 3) {
            what = "DeSerializeFMUstate(state = NULL)";
            if (a_ser_size(h->c, s, &n) < 3 && n < sizeof big) {
                a_serialize(h->c, s, (unsigned char *)big, n);
                r = a_deserialize(h->c, (unsigned char *)big, n, NULL);
            } else r = 3, logged_error = 1;
        }
        a_free_state(h->c, &s);
        break;
    }
    }
    if (zero) {
        if (fn_allowed == A && r >= 3 && h->clean && !(h->configured && h->st <= S_INIT))
            FIND(null_n0_refused, "%s refused in %s", what, STATE_NAME[h->st]);
        if (fn_allowed == F && r < 3) FIND(forbidden, "%s in %s", what, STATE_NAME[h->st]);
        return;
    }
    (void)out_pointer;
    if (r < 3) FIND(null_accepted, "%s answered %d in %s", what, r, STATE_NAME[h->st]);
    else judge_error_unchanged(h, &before, what);
    (void)fn_allowed;
}

/* ---- one random call -------------------------------------------------------------------------- */
static void set_call(Host *h) {
    /* 1-3 variables of one type; the call is allowed if every variable may be set now */
    unsigned vr[3];
    double v[3];
    int iv[3];
    int n = 1 + (int)below(3), allowed = A, valid = 1, boolean = n_bools > 0 && chance(0.15);
    for (int i = 0; i < n; i++) {
        const CmVar *var;
        if (boolean) var = var_of(bools[below((unsigned)n_bools)]);
        else if (chance(0.5) && n_inputs) var = var_of(inputs[below((unsigned)n_inputs)]);
        else var = &CM_VARS[below(CM_N_VARS)];
        if (!boolean && var->type != 'R') var = var_of(reals[below((unsigned)n_reals)]);
        vr[i] = var->vr;
        int m = may_set(var, h->me, h->st);
        if (m == F) allowed = F;
        else if (m == U && allowed == A) allowed = U;
        if (boolean) {   /* true and false are both valid values of a Boolean parameter */
            iv[i] = chance(0.5) ? (int)below(2) : (isnan(var->start) ? 0 : (int)var->start);
        } else if (var->causality == 'i') {
            v[i] = typical(var);
        } else if (var->causality == 'p' || is_state(var->vr)) {   /* its own value: valid */
            double cur = var->start;
            if (table(F_GET, h->me, h->st) == A) a_get_real(h->c, &var->vr, 1, &cur);
            v[i] = cur;
            if (isnan(cur)) valid = 0;
        } else {
            v[i] = typical(var);
        }
        if (chance(0.05)) { v[i] = hostile(); valid = 0; }
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < i; j++) if (vr[i] == vr[j]) valid = 0;   /* a vr twice: not judged */
    Obs before;
    int watch = allowed != A || !valid || !h->clean || chance(0.25);   /* an Error is likely */
    if (watch) observe(h, &before);
    int r = boolean ? a_set_bool(h->c, vr, (size_t)n, iv) : a_set_real(h->c, vr, (size_t)n, v);
    judge(h, allowed, r, valid, boolean ? "SetBoolean" : "SetReal");
    if (r >= 3) {
        if (watch) judge_error_unchanged(h, &before, boolean ? "SetBoolean" : "SetReal");
        return;
    }
    if (!valid) h->clean = 0;
    if (boolean)
        for (int i = 0; i < n; i++)
            if (iv[i] != (int)var_of(vr[i])->start) h->configured = 1;
    if (r < 3 && !boolean && table(F_GET, h->me, h->st) == A && valid) {
        double back[3];
        if (a_get_real(h->c, vr, (size_t)n, back) < 3)
            for (int i = 0; i < n; i++)
                if (back[i] != v[i]) {
                    FIND(set_get, "%s set to %.17g, read %.17g", var_of(vr[i])->name, v[i], back[i]);
                    break;
                }
    }
}

static void get_call(Host *h) {
    int allowed = table(F_GET, h->me, h->st);
    unsigned vr[4];
    double v[4];
    int n = 1 + (int)below(4), valid = 1, only_listed = 1;
    for (int i = 0; i < n; i++) {
        vr[i] = reals[below((unsigned)n_reals)];
        const CmVar *var = var_of(vr[i]);
        if (var->causality != 'o' && !is_initial_unknown(vr[i])) only_listed = 0;
    }
#if FMI_VERSION == 2
    if (h->st == S_INIT && allowed == A && !only_listed) allowed = U;   /* condition 2 */
#else
    (void)only_listed;
#endif
    if (chance(0.05)) { vr[0] = 100000u + below(10); valid = 0; }
    Obs before;
    int risky = allowed == F || !valid;
    if (risky) observe(h, &before);
    int r = a_get_real(h->c, vr, (size_t)n, v);
    judge(h, allowed, r, valid && !past(h, h->t), "GetReal");
    if (r < 3) {
        for (int i = 0; i < n; i++) {   /* inputs and parameters read back what the host set */
            const CmVar *var = var_of(vr[i]);
            if (r == 0 && var && var->causality != 'i' && var->causality != 'p' && !isfinite(v[i]))
                FIND(nonfinite, "GetReal(%s) = %g with OK", var->name, v[i]);
        }
        if (r == 0 && past(h, h->t) && h->me && h->st != S_TERM)   /* allowance: Warning */
            FIND(past_stop, "GetReal at t = %.17g past stopTime %.17g answered OK", h->t, h->stop);
    }
    if (r >= 3 && risky) judge_error_unchanged(h, &before, "GetReal");
}

static void me_array_call(Host *h, Fn fn) {
    double x[CM_N_STATES + CM_N_INDICATORS + 2];
    size_t n = fn == F_GETINDICATORS ? CM_N_INDICATORS : CM_N_STATES;
    int allowed = table(fn, h->me, h->st), valid = 1;
    if (n == 0 && fn == F_GETINDICATORS) return;
    if (chance(0.05)) { n += 1; valid = 0; }   /* a wrong length */
    Obs before;
    int watch = allowed != A || !valid || !h->clean || past(h, h->t) || chance(0.25);
    if (watch) observe(h, &before);
    int r = 3;
    const char *what = "";
    switch (fn) {
    case F_GETINDICATORS: what = "GetEventIndicators"; r = a_get_indicators(h->c, x, n); break;
    case F_GETSTATES: what = "GetContinuousStates"; r = a_get_states(h->c, x, n); break;
    case F_GETDERIVATIVES: what = "GetDerivatives"; r = a_get_derivs(h->c, x, n); break;
    case F_GETNOMINALS: what = "GetNominalsOfContinuousStates"; r = a_get_nominals(h->c, x, n); break;
    default: break;
    }
    int evaluates = fn == F_GETDERIVATIVES || fn == F_GETINDICATORS;
    judge(h, allowed, r, valid && !(evaluates && past(h, h->t)), what);
    if (r < 3) {
        check_finite(x, n, what, r);
        if (fn == F_GETNOMINALS)
            for (size_t i = 0; i < n; i++)
                if (!(x[i] > 0)) { FIND(nominal, "nominal[%zu] = %g", i, x[i]); break; }
        if (r == 0 && evaluates && past(h, h->t) && h->st != S_TERM)   /* allowance: Warning */
            FIND(past_stop, "%s at t = %.17g past stopTime %.17g answered OK", what, h->t, h->stop);
    } else if (watch) {
        judge_error_unchanged(h, &before, what);
    }
}

static void lifecycle_call(Host *h, Fn fn) {
    int allowed = table(fn, h->me, h->st), r = 3;
    Obs before;
    /* the instance's values before the call, where an Error is likely (a call the table
     * forbids, a dirty instance, past stopTime) and for a quarter of the others (hostile
     * arguments are drawn below) */
    int watch = allowed != A || !h->clean || past(h, h->t) || chance(0.25);
    if (watch) observe(h, &before);
    const char *what = "";
    int to = h->st, valid = 1;
    switch (fn) {
    case F_SETUP:
#if FMI_VERSION == 2
        what = "SetupExperiment";
        {
            double stop = h->start + pow(10.0, -2 + 4 * uniform());
            int def = chance(0.6);
            r = CALL("SetupExperiment", fmi2SetupExperiment(h->c, fmi2False, 0, h->start, def, stop));
            if (r < 3 && allowed == A) { h->stopDefined = def; h->stop = stop; h->setup = 1; }
        }
#endif
        break;
    case F_ENTERINIT: {
        what = "EnterInitializationMode";
        double stop = h->start + pow(10.0, -2 + 4 * uniform());
        int def = chance(0.6);
        r = a_enter_init(h->c, def, h->start, stop);
#if FMI_VERSION == 3
        if (r < 3 && allowed == A) { h->stopDefined = def; h->stop = stop; }
#endif
        to = S_INIT;
        break;
    }
    case F_EXITINIT: what = "ExitInitializationMode"; r = a_exit_init(h->c);
        to = h->me ? S_EVENT : S_STEP; break;
    case F_TERMINATE: what = "Terminate"; r = a_terminate(h->c); to = S_TERM; break;
    case F_RESET: what = "Reset"; r = a_reset(h->c); to = S_INST; break;
    case F_ENTEREVENT: what = "EnterEventMode"; r = a_enter_event(h->c); to = S_EVENT; break;
    case F_ENTERCT: what = "EnterContinuousTimeMode"; r = a_enter_ct(h->c); to = S_CT; break;
    case F_NEWDISCRETE: {
        int needed = 0;
        what = "NewDiscreteStates";
        r = a_new_discrete(h->c, &needed, 0);
        break;
    }
    case F_COMPLETED: what = "CompletedIntegratorStep"; r = a_completed(h->c, 0); break;
    case F_SETTIME: {
        what = "SetTime";
        double t = h->t + (chance(0.9) ? pow(10.0, -4 + 3 * uniform()) : pow(10.0, 4 * uniform()));
        if (chance(0.05)) { t = hostile(); valid = 0; }
        if (chance(0.03)) { t = h->t - 1.0; valid = 0; }   /* backwards */
        r = a_set_time(h->c, t);
        if (r < 3 && allowed != F) { if (!isfinite(t)) h->clean = 0; h->t = t; }
        break;
    }
    case F_SETSTATES: {
        what = "SetContinuousStates";
        double x[CM_N_STATES + 2];
        if (CM_N_STATES == 0) return;
        if (a_get_states(h->c, x, CM_N_STATES) >= 3) for (int i = 0; i < CM_N_STATES; i++) x[i] = 0;
        for (int i = 0; i < CM_N_STATES; i++) x[i] += 1e-4 * (2 * uniform() - 1);
        if (chance(0.05)) { x[below(CM_N_STATES)] = hostile(); valid = 0; }
        r = a_set_states(h->c, x, CM_N_STATES);
        if (r < 3 && !valid) h->clean = 0;
        break;
    }
    case F_DOSTEP: {
        what = "DoStep";
        double dt = pow(10.0, -4 + 2 * uniform()), t = h->t;
        if (chance(0.03)) dt = pow(10.0, -1 + 2 * uniform());
        if (chance(0.01) && max_long_step > 10) {   /* a long step: one call, bounded time */
            dt = pow(10.0, 1 + log10(max_long_step / 10) * uniform());
            n_long_steps++;
        }
        if (chance(0.03)) dt = chance(0.5) ? hostile() : -dt;
        /* a step beyond 1e6 s or below 1e-12 s may be refused for want of precision; a long
         * step (over 0.1 s) may meet a chattering contact the model refuses (the Zeno rule):
         * "refused" judges the steps a host takes, up to 0.1 s */
        valid = isfinite(dt) && dt >= 1e-12 && dt <= 1e6;
        int judged_step = valid && dt <= 0.1;
        if (chance(0.02)) { t = h->t + 1.0; valid = 0; }   /* not the current communication point */
        r = a_dostep(h->c, t, dt, 0);
        if (isfinite(dt) && dt > 0 && past(h, t + dt)) {
            if (r < 3) FIND(past_stop, "DoStep to %.17g past stopTime %.17g answered %d", t + dt, h->stop, r);
            valid = 0;
        }
        if (r < 3 && allowed != F) h->t = t + dt;
        if (r < 3 && !valid) h->clean = 0;
        valid = judged_step && valid;
        break;
    }
    case F_NUMBEROF: {
#if FMI_VERSION == 3
        size_t n = 12345;
        int ind = chance(0.5);
        what = ind ? "GetNumberOfEventIndicators" : "GetNumberOfContinuousStates";
        r = ind ? CALL(what, fmi3GetNumberOfEventIndicators(h->c, &n))
                : CALL(what, fmi3GetNumberOfContinuousStates(h->c, &n));
        if (r < 3 && allowed == A && n != (size_t)(ind ? CM_N_INDICATORS : CM_N_STATES))
            FIND(count_mismatch, "%s = %zu", what, n);
#else
        return;
#endif
        break;
    }
    default: return;
    }
    if ((fn == F_ENTERINIT || fn == F_EXITINIT) && h->configured) valid = 0;
    /* model exchange: the solution advanced past stopTime must be refused (FMI 2.0.4 2.1.6,
     * FMI 3.0.2 2.3.2: "the FMU has to return Error") */
    if ((fn == F_COMPLETED || fn == F_ENTEREVENT) && h->me && past(h, h->t)) {
        valid = 0;
        if (r < 3 && allowed == A)
            FIND(past_stop, "%s at t = %.17g past stopTime %.17g answered %d", what, h->t, h->stop, r);
    }
    judge(h, allowed, r, valid && !(fn == F_SETTIME && past(h, h->t)), what);
    if (r >= 3) { if (watch) judge_error_unchanged(h, &before, what); return; }
    if (allowed == F) {   /* accepted although forbidden (counted): follow the FMU's answer no further */
        h->clean = 0;
        return;
    }
    if (fn == F_RESET) {
        h->t = h->start;
        h->clean = 1;
        h->setup = 0;
        h->configured = 0;
        h->stopDefined = 0;
    }
    if (fn == F_ENTEREVENT) h->ev_time = h->t;
    if (fn == F_EXITINIT) h->configured = 0;   /* the FMU accepted the Boolean parameters */
    h->st = to;
}

static void dirder_call(Host *h, int adjoint) {
    int allowed = table(adjoint ? F_ADJDER : F_DIRDER, h->me, h->st);
#if FMI_VERSION == 2
    if (adjoint) return;
#endif
    unsigned u[2] = {real_outputs[below((unsigned)n_real_outputs)], reals[below((unsigned)n_reals)]};
    unsigned k[2] = {n_inputs ? inputs[below((unsigned)n_inputs)] : reals[0], reals[below((unsigned)n_reals)]};
    double seed[2] = {1, 0}, sens[2];
    Obs before;
    int risky = allowed == F;
    if (risky) observe(h, &before);
    int r;
#if FMI_VERSION == 3
    if (adjoint) r = a_adjder(h->c, u, 1, k, 1, seed, sens);
    else
#endif
    r = a_dirder(h->c, u, 1, k, 1, seed, sens);
    judge(h, allowed, r, 0, adjoint ? "GetAdjointDerivative" : "GetDirectionalDerivative");
    if (r < 3) check_finite(sens, 1, "directional derivative", r);
    if (r >= 3 && risky) judge_error_unchanged(h, &before, "GetDirectionalDerivative");
}

/* model exchange as an integrating host does it (explicit Euler, FMI 2.0.4 section 3.2.3
 * pseudocode): time, states, CompletedIntegratorStep, and an event when an indicator changes
 * sign; so that the states move and contacts open */
static void integrate(Host *h) {
    if (!h->me || h->st != S_CT || CM_N_STATES == 0) return;
    double x[CM_N_STATES + 1], dx[CM_N_STATES + 1], z0[CM_N_INDICATORS + 1], z1[CM_N_INDICATORS + 1];
    double dt = pow(10.0, -5 + 2 * uniform());
    int steps = 1 + (int)below(40);
    if (a_get_states(h->c, x, CM_N_STATES) >= 3) return;
    if (CM_N_INDICATORS > 0 && a_get_indicators(h->c, z0, CM_N_INDICATORS) >= 3) return;
    for (int k = 0; k < steps; k++) {
        if (past(h, h->t + dt)) return;
        if (a_get_derivs(h->c, dx, CM_N_STATES) >= 3) return;
        for (int i = 0; i < CM_N_STATES; i++) x[i] += dt * dx[i];
        if (a_set_time(h->c, h->t + dt) >= 3) return;
        h->t += dt;
        if (a_set_states(h->c, x, CM_N_STATES) >= 3) return;
        if (a_completed(h->c, 0) >= 3) return;
        if (CM_N_INDICATORS > 0) {
            if (a_get_indicators(h->c, z1, CM_N_INDICATORS) >= 3) return;
            for (int i = 0; i < CM_N_INDICATORS; i++)
                if ((z0[i] > 0) != (z1[i] > 0)) {   /* a state event: to Event Mode */
                    lifecycle_call(h, F_ENTEREVENT);
                    return;
                }
        }
    }
}

/* a call that moves the instance on, as a host would (chosen among the allowed ones) */
static void progress(Host *h) {
    switch (h->st) {
    case S_INST:
#if FMI_VERSION == 2
        if (!h->setup && chance(0.7)) { lifecycle_call(h, F_SETUP); return; }
#endif
        if (chance(0.3)) { set_call(h); return; }
        lifecycle_call(h, F_ENTERINIT);
        return;
    case S_INIT:
        if (chance(0.25)) { set_call(h); return; }
        if (chance(0.25)) { check_derivatives(h); return; }
        lifecycle_call(h, F_EXITINIT);
        return;
    case S_EVENT:
        if (chance(0.15)) { null_call(h, 18); return; }   /* NULL event info before the update */
        if (chance(0.2)) { set_call(h); return; }
        if (chance(0.4)) { lifecycle_call(h, F_NEWDISCRETE); return; }
        lifecycle_call(h, F_ENTERCT);
        return;
    case S_CT: {
        unsigned w = below(12);
        if (w >= 10) { integrate(h); return; }
        if (w < 3) lifecycle_call(h, F_SETTIME);
        else if (w < 5) lifecycle_call(h, F_SETSTATES);
        else if (w < 6) lifecycle_call(h, F_COMPLETED);
        else if (w < 7) lifecycle_call(h, F_ENTEREVENT);
        else if (w < 8) set_call(h);
        else me_array_call(h, F_GETDERIVATIVES);
        return;
    }
    case S_STEP:
        if (chance(0.35)) { set_call(h); return; }
        lifecycle_call(h, F_DOSTEP);
        return;
    default:
        if (chance(0.5)) get_call(h);
        else lifecycle_call(h, F_RESET);
        return;
    }
}

static void random_call(Host *h) {
    unsigned w = below(100);
    if (w < 45) { progress(h); return; }
    if (w < 52) { get_call(h); return; }
    if (w < 57) { set_call(h); return; }
    if (w < 63) { check_derivatives(h); return; }
    if (w < 65) { check_derivative_reads(h); return; }
    if (w < 68) { check_split(h); return; }
    if (w < 70) { check_states(h); return; }
    if (w < 76) { null_call(h, -1); return; }
    if (w < 79) { dirder_call(h, chance(0.5)); return; }
    static const Fn ANY[] = {F_SETUP, F_ENTERINIT, F_EXITINIT, F_TERMINATE, F_RESET, F_ENTEREVENT,
                             F_NEWDISCRETE, F_ENTERCT, F_COMPLETED, F_SETTIME, F_SETSTATES,
                             F_DOSTEP, F_NUMBEROF, F_GETINDICATORS, F_GETSTATES, F_GETDERIVATIVES,
                             F_GETNOMINALS};
    Fn fn = ANY[below(sizeof ANY / sizeof ANY[0])];
    if (fn == F_RESET && chance(0.7)) fn = F_NUMBEROF;   /* resets end too much */
    if (fn >= F_GETINDICATORS && fn <= F_GETNOMINALS) {
        if (!h->me && CM_HAS_ME == 0) return;
        if (!h->me) {   /* an ME function on a CS instance: Error */
            Obs before;
            observe(h, &before);
            double x[CM_N_STATES + 2];
            int r = fn == F_GETSTATES ? a_get_states(h->c, x, CM_N_STATES) :
                    fn == F_GETDERIVATIVES ? a_get_derivs(h->c, x, CM_N_STATES) :
                    fn == F_GETNOMINALS ? a_get_nominals(h->c, x, CM_N_STATES) :
                    a_get_indicators(h->c, x, CM_N_INDICATORS);
            judge(h, F, r, 0, "a model-exchange function on a co-simulation instance");
            if (r >= 3) judge_error_unchanged(h, &before, "ME function on CS");
            return;
        }
        me_array_call(h, fn);
        return;
    }
    if (!h->me && (fn == F_ENTEREVENT || fn == F_NEWDISCRETE || fn == F_ENTERCT || fn == F_COMPLETED
                   || fn == F_SETTIME || fn == F_SETSTATES) && CM_HAS_ME == 0) return;
    if (h->me && fn == F_DOSTEP) {   /* a CS function on an ME instance */
        Obs before;
        observe(h, &before);
        int r = a_dostep(h->c, h->t, 1e-3, 0);
        judge(h, F, r, 0, "DoStep on a model-exchange instance");
        if (r >= 3) judge_error_unchanged(h, &before, "DoStep on ME");
        return;
    }
    if (!h->me && fn >= F_ENTEREVENT && fn <= F_SETSTATES) {   /* ME functions on CS */
        Obs before;
        observe(h, &before);
        int r = 3, needed;
        switch (fn) {
        case F_ENTEREVENT: r = a_enter_event(h->c); break;
        case F_NEWDISCRETE: r = a_new_discrete(h->c, &needed, 0); break;
        case F_ENTERCT: r = a_enter_ct(h->c); break;
        case F_COMPLETED: r = a_completed(h->c, 0); break;
        case F_SETTIME: r = a_set_time(h->c, h->t + 1e-3); break;
        default: { double x[CM_N_STATES + 2] = {0}; r = a_set_states(h->c, x, CM_N_STATES); }
        }
        judge(h, F, r, 0, "a model-exchange function on a co-simulation instance");
        if (r >= 3) judge_error_unchanged(h, &before, "ME function on CS");
        return;
    }
    lifecycle_call(h, fn);
}

static int run(uint64_t seed, long nseq) {
    rng = seed * 0x9E3779B97F4A7C15ull + 1;
    for (int i = 0; i < 8; i++) rnd();
    classify();
    for (seq_no = 0; seq_no < nseq; seq_no++) {
        Host h;
        int me = CM_HAS_ME && chance(0.5);
        if (!host_new(&h, me)) { FIND(refused, "Instantiate returned NULL"); continue; }
        int len = 10 + (int)below(60);
        for (int i = 0; i < len; i++) random_call(&h);
        a_free(h.c);
        n_sequences++;
        if (seq_no % 1000 == 999) {   /* every instance freed: the heap must not grow */
            long live = (long)__sanitizer_get_current_allocated_bytes();
            if (!n_heap_first) n_heap_first = live;
            else if (live > n_heap_last && live > n_heap_first + 65536)
                FIND(memory, "live heap %ld bytes after sequence %ld, %ld after the first 1000",
                     live, seq_no, n_heap_first);
            n_heap_last = live;
        }
    }
    print_counters();
    return total_findings() ? 3 : 0;
}

int main(int argc, char **argv) {
    signal(SIGALRM, on_alarm);
    if (getenv("CONTRACT_MAX_STEP")) max_long_step = atof(getenv("CONTRACT_MAX_STEP"));
    if (argc >= 3) {
        if (argc >= 4) split_tol = atof(argv[3]);
        return run(strtoull(argv[1], NULL, 10), atol(argv[2]));
    }
    fprintf(stderr, "usage: %s SEED N [SPLIT_TOL]\n", argv[0]);
    return 2;
}
