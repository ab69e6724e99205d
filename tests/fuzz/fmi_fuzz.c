/* fmi_fuzz.c: random FMI call sequences against a native FMU compiled from its own sources.
 *
 * Built by tests/fuzz/fuzz_support.py with gcc -fsanitize=address,undefined together with the
 * FMU's sources/ folder (fmi2Functions.c or fmi3Functions.c, instance.c, model.c, the model's
 * physics), -DFMI_VERSION=2 or 3. It calls the FMI functions as a host would and, because it is
 * linked with the glue, also looks inside the instance (instance.h) to judge each call:
 *
 *  - forbidden: a call that the standard's state table forbids (its own table below, written
 *    from FMI 2.0.4 sections 3.2.3 / 4.2.4 and FMI 3.0 section 2.3 and chapters 3-4, not taken
 *    from the FMU), a set of a variable its causality/variability forbids now, or a step
 *    past stopTime, answered OK or Warning; in model exchange past stopTime an event or a
 *    completed integrator step answered OK or Warning, SetTime answered other than Warning,
 *    GetReal / GetDerivatives answered OK (docs/native_fmu.md: the solution must not advance
 *    past stopTime, an integrator's trial evaluation there is warned about);
 *  - changed: a call answered Error that changed the instance (its state compared before and
 *    after, both brought up to date with inst_settle, so that lazily computed outputs count as
 *    unchanged): model.h promises an error leaves the instance as it was;
 *  - unlogged: an Error (or a NULL instance) with no message to the logger;
 *  - nonfinite: a Real read with OK that is not finite;
 *  - mismatch: the instance's lifecycle state differs from the one the table predicts;
 *  - refused: a call the table allows, with valid arguments, that the FMU refused (reported,
 *    not a failure: invalid parameters or inputs the fuzzer set make some steps fail).
 * Sanitizer reports abort the run (-fno-sanitize-recover); leaks are reported at exit; the live
 * heap (__sanitizer_get_current_allocated_bytes) is sampled after every 1000 sequences, when
 * every instance is freed: it must not grow.
 *
 * Usage: fmi_fuzz fuzz SEED N     N random sequences (seeded, reproducible)
 *        fmi_fuzz case NAME       one of the regression cases of issues 17 and 33 (cases())
 * Output: one line "key value" per counter. Exit 0, or 3 when a check failed.
 */
#define _POSIX_C_SOURCE 200809L
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the live heap, from the sanitizer runtime (its header is not always installed) */
size_t __sanitizer_get_current_allocated_bytes(void);

#include "instance.h"
#ifndef STATE_TOKEN_LEN
/* the glue before issue 17 (its saved-state header, no checksum): only the cases build, so
 * that each can be shown to fail there */
typedef struct {
    uint32_t tag, version;
    uint64_t size;
    int32_t type, fmiVersion;
    char token[64];
} FMUStateHeader;
#endif
#if FMI_VERSION == 2
#include "fmi2Functions.h"
#else
#include "fmi3Functions.h"
#endif

/* ---- random numbers (xorshift64*: the same sequence on every platform) ---------------------- */
static uint64_t rng_state = 1;
static uint64_t rnd(void) {
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}
static unsigned below(unsigned n) { return n ? (unsigned)(rnd() % n) : 0; }
static double uniform(void) { return (double)(rnd() >> 11) / 9007199254740992.0; }
static int chance(double p) { return uniform() < p; }

/* ---- counters ------------------------------------------------------------------------------- */
static long n_calls, n_forbidden, n_changed, n_unlogged, n_nonfinite, n_mismatch, n_refused;
static long n_sequences, n_errors, n_states_deserialized, n_forged_refused, n_forged_accepted;
static int verbose = 3;   /* print the first few findings */

static void finding(long *counter, const char *what, const char *fmt, ...) {
    (*counter)++;
    if (verbose > 0) {
        verbose--;
        va_list ap;
        va_start(ap, fmt);
        fprintf(stderr, "fuzz: %s (sequence %ld, call %ld): ", what, n_sequences, n_calls);
        vfprintf(stderr, fmt, ap);
        fputc('\n', stderr);
        va_end(ap);
    }
}

/* ---- the logger ----------------------------------------------------------------------------- */
static long log_errors;   /* messages with status Error since the last reset */
static char last_message[1200];

#if FMI_VERSION == 2
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    if (status >= fmi2Error) log_errors++;
    snprintf(last_message, sizeof last_message, "%s", message);
}
static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};
#else
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env; (void)category;
    if (status >= fmi3Error) log_errors++;
    snprintf(last_message, sizeof last_message, "%s", message);
}
#endif

/* ---- the standard's state table (the fuzzer's own copy) -------------------------------------- */
enum { I_ = StateInstantiated, N_ = StateInitializationMode, E_ = StateEventMode,
       C_ = StateContinuousTimeMode, S_ = StateStepComplete, T_ = StateTerminated };
enum { BOTH, CS, ME };

typedef enum {
    F_SETDEBUG, F_SETUP, F_ENTERINIT, F_EXITINIT, F_TERMINATE, F_RESET,
    F_GETREAL, F_GETINT, F_GETBOOL, F_GETSTRING, F_SETREAL, F_SETINT, F_SETBOOL, F_SETSTRING,
    F_GETSTATE, F_SETSTATE, F_FREESTATE, F_SERIALIZE, F_DESERIALIZE, F_DIRDER, F_ADJDER,
    F_ENTEREVENT, F_NEWDISCRETE, F_ENTERCT, F_COMPLETED, F_SETTIME, F_SETSTATES, F_GETINDICATORS,
    F_GETSTATES, F_GETDERIVATIVES, F_GETNOMINALS, F_DOSTEP, F_GETSTATUS, F_UNSUPPORTED, F_FREE,
    N_FUNCTIONS
} Function;

typedef struct { const char *name; int states; int iface; } Rule;

#define ALL_ (I_ | N_ | E_ | C_ | S_ | T_)
static const Rule RULES[N_FUNCTIONS] = {
#if FMI_VERSION == 2
    [F_SETDEBUG] = {"SetDebugLogging", ALL_, BOTH},
    [F_SETUP] = {"SetupExperiment", I_, BOTH},
    [F_ENTERINIT] = {"EnterInitializationMode", I_, BOTH},
    [F_EXITINIT] = {"ExitInitializationMode", N_, BOTH},
    [F_TERMINATE] = {"Terminate", E_ | C_ | S_, BOTH},
    [F_RESET] = {"Reset", ALL_, BOTH},
    [F_GETREAL] = {"GetReal", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_GETINT] = {"GetInteger", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_GETBOOL] = {"GetBoolean", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_GETSTRING] = {"GetString", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_SETREAL] = {"SetReal", I_ | N_ | E_ | C_ | S_, BOTH},
    [F_SETINT] = {"SetInteger", I_ | N_ | E_ | S_, BOTH},
    [F_SETBOOL] = {"SetBoolean", I_ | N_ | E_ | S_, BOTH},
    [F_SETSTRING] = {"SetString", I_ | N_ | E_ | S_, BOTH},
    [F_DIRDER] = {"GetDirectionalDerivative", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_ADJDER] = {"(no adjoint in FMI 2)", 0, BOTH},
    [F_ENTEREVENT] = {"EnterEventMode", E_ | C_, ME},
    [F_NEWDISCRETE] = {"NewDiscreteStates", E_, ME},
    [F_GETINDICATORS] = {"GetEventIndicators", N_ | E_ | C_ | T_, ME},
    [F_GETSTATES] = {"GetContinuousStates", N_ | E_ | C_ | T_, ME},
    /* FMI 2.0.4 section 3.2.3: x in initialization mode for both (and its FMI 2.0.1 note) */
    [F_GETDERIVATIVES] = {"GetDerivatives", N_ | E_ | C_ | T_, ME},
    [F_GETNOMINALS] = {"GetNominalsOfContinuousStates", I_ | N_ | E_ | C_ | T_, ME},
    [F_GETSTATUS] = {"GetRealStatus", S_ | T_, CS},
#else
    [F_SETDEBUG] = {"SetDebugLogging", ALL_, BOTH},
    [F_SETUP] = {"(no setupExperiment in FMI 3)", 0, BOTH},
    [F_ENTERINIT] = {"EnterInitializationMode", I_, BOTH},
    [F_EXITINIT] = {"ExitInitializationMode", N_, BOTH},
    [F_TERMINATE] = {"Terminate", E_ | C_ | S_, BOTH},
    [F_RESET] = {"Reset", ALL_, BOTH},
    [F_GETREAL] = {"GetFloat64", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_GETINT] = {"GetInt32", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_GETBOOL] = {"GetBoolean", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_GETSTRING] = {"GetString", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_SETREAL] = {"SetFloat64", I_ | N_ | E_ | C_ | S_, BOTH},
    [F_SETINT] = {"SetInt32", I_ | N_ | E_ | S_, BOTH},
    [F_SETBOOL] = {"SetBoolean", I_ | N_ | E_ | S_, BOTH},
    [F_SETSTRING] = {"SetString", I_ | N_ | E_ | S_, BOTH},
    [F_DIRDER] = {"GetDirectionalDerivative", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_ADJDER] = {"GetAdjointDerivative", N_ | E_ | C_ | S_ | T_, BOTH},
    [F_ENTEREVENT] = {"EnterEventMode", C_, ME},   /* CS: hasEventMode is false */
    [F_NEWDISCRETE] = {"UpdateDiscreteStates", E_, ME},
    [F_GETINDICATORS] = {"GetEventIndicators", N_ | E_ | C_ | T_, ME},
    [F_GETSTATES] = {"GetContinuousStates", N_ | E_ | C_ | T_, ME},
    [F_GETDERIVATIVES] = {"GetContinuousStateDerivatives", N_ | E_ | C_ | T_, ME},
    /* FMI 3.0.2 sections 2.3.3, 2.3.4 (initialized) and 2.3.8 (terminated) */
    [F_GETNOMINALS] = {"GetNominalsOfContinuousStates", N_ | E_ | C_ | T_, ME},
    [F_GETSTATUS] = {"(no GetStatus in FMI 3)", 0, CS},
#endif
    [F_GETSTATE] = {"GetFMUstate", ALL_, BOTH},
    [F_SETSTATE] = {"SetFMUstate", ALL_, BOTH},
    [F_FREESTATE] = {"FreeFMUstate", ALL_, BOTH},
    [F_SERIALIZE] = {"SerializeFMUstate", ALL_, BOTH},
    [F_DESERIALIZE] = {"DeSerializeFMUstate", ALL_, BOTH},
    [F_ENTERCT] = {"EnterContinuousTimeMode", E_, ME},
    [F_COMPLETED] = {"CompletedIntegratorStep", C_, ME},
    /* FMI 2.0.4 section 3.2.3: event mode only under condition 8, "only for a Pure
     * Discrete-Time FMU" (these have states); FMI 3.0.2: section 3.2.1, not in 2.3.5 */
    [F_SETTIME] = {"SetTime", C_, ME},
    [F_SETSTATES] = {"SetContinuousStates", C_, ME},
    [F_DOSTEP] = {"DoStep", S_, CS},
    [F_UNSUPPORTED] = {"(a function this FMU does not provide)", 0, BOTH},
    [F_FREE] = {"FreeInstance", ALL_, BOTH},
};

/* ---- the host's view of one instance ---------------------------------------------------------- */
#define MAX_SAVED 3
#define MAX_BYTES 2
typedef struct {
    void *p;          /* FMU state pointer */
    int lifecycle;    /* what the table says the instance is in after setting it */
    int stopDefined;
    double stop;
} Saved;

typedef struct {
    ModelInstance *c;
    InterfaceType type;
    int lifecycle;        /* the table's state */
    int stopDefined;      /* the table's stopTime */
    double stop;
    Saved saved[MAX_SAVED];
    uint8_t *bytes[MAX_BYTES];
    size_t size[MAX_BYTES];
} Host;

static int allowed(const Host *h, Function f) {
    const Rule *r = &RULES[f];
    if (r->iface == CS && h->type != CoSimulation) return 0;
    if (r->iface == ME && h->type != ModelExchange) return 0;
    return (r->states & h->lifecycle) != 0;
}

/* ---- hostile values ----------------------------------------------------------------------- */
static double hostile_double(double typical) {
    static const double special[] = {0.0, -1.0, 1.0, 1e304, -1e304, DBL_MIN, DBL_MAX, -DBL_MAX,
                                     5e-324, 1e-300, 1e9, -1e9, 0.5, 2.0};
    unsigned k = below(10);
    if (k < 5) return typical * (1.0 + 0.1 * (uniform() - 0.5));   /* near a sensible value */
    if (k == 5) return NAN;
    if (k == 6) return chance(0.5) ? INFINITY : -INFINITY;
    if (k == 7) return (uniform() - 0.5) * 2e3;
    return special[below(sizeof special / sizeof special[0])];
}

static unsigned pick_vr(VariableType type) {
    unsigned k = below(20);
    if (k == 0) return N_VARIABLES + below(3);   /* unknown (FMI 3: N_VARIABLES is time) */
    if (k == 1) return UINT_MAX - below(2);
    for (int tries = 0; tries < 50; tries++) {   /* mostly a variable of the right type */
        unsigned vr = below(N_VARIABLES);
        if (VARIABLES[vr].type == type || k == 2) return vr;
    }
    return below(N_VARIABLES);
}

static double start_of(unsigned vr) {
    double s = VARIABLES[vr].start;
    return isnan(s) || s == 0.0 ? 1.0 : s;
}

/* may the variable be set in this state, according to the standard? */
static int is_state(unsigned vr) {
    for (int i = 0; i < N_STATES; i++)
        if (STATE_VR[i] == vr) return 1;
    return 0;
}

static int may_set(const Host *h, unsigned vr, VariableType type) {
    if (vr >= N_VARIABLES || VARIABLES[vr].type != type) return 0;
    const VariableInfo *v = &VARIABLES[vr];
    /* a continuous-time state: FMI 2.0.4 section 3.2.3 condition 5 (continuous-time mode);
     * FMI 3.0.2 sections 3.2.1 and 2.3.5 (event mode: states with reinit = false) */
    if (h->type == ModelExchange && is_state(vr) &&
        (h->lifecycle == C_ || (FMI_VERSION == 3 && h->lifecycle == E_))) return 1;
    if (v->causality == CAUSALITY_INPUT) return 1;
    if (v->causality != CAUSALITY_PARAMETER) return 0;
    if (v->fixed) return (h->lifecycle & (I_ | N_)) != 0;
    return (h->lifecycle & (I_ | N_ | E_ | S_)) != 0;   /* tunable: not in continuous-time mode */
}

#ifdef STATE_TOKEN_LEN
/* ---- one instance's state for comparisons ------------------------------------------------- */
static InstanceState *settled(ModelInstance *c, const InstanceState *st) {
    static InstanceState out;
    InstanceState keep;
    memcpy(&keep, &c->st, sizeof keep);
    memcpy(&c->st, st, sizeof *st);
    inst_settle(c);
    memcpy(&out, &c->st, sizeof out);
    memcpy(&c->st, &keep, sizeof keep);
    return &out;
}

#endif

/* ---- calls ------------------------------------------------------------------------------- */
#if FMI_VERSION == 2
#define OKISH(s) ((s) == fmi2OK || (s) == fmi2Warning)
#else
#define OKISH(s) ((s) == fmi3OK || (s) == fmi3Warning)
#endif

static ModelInstance *instantiate(InterfaceType type, const char *name, const char *token,
                                  int hostile) {
#if FMI_VERSION == 2
    fmi2Type t = type == CoSimulation ? fmi2CoSimulation : fmi2ModelExchange;
    if (hostile == 3) t = (fmi2Type)7;
    return (ModelInstance *)fmi2Instantiate(name, t, token, "file:///tmp/resources", &CALLBACKS,
                                            fmi2False, chance(0.5));
#else
    if (type == ModelExchange)
        return (ModelInstance *)fmi3InstantiateModelExchange(name, token, "/tmp/resources",
                                                             fmi3False, chance(0.5), NULL, logger);
    return (ModelInstance *)fmi3InstantiateCoSimulation(name, token, "/tmp/resources", fmi3False,
                                                        chance(0.5), hostile == 3, fmi3False,
                                                        NULL, 0, NULL, logger, NULL);
#endif
}

static int has_me(void) { return HAS_MODEL_EXCHANGE; }

static int new_host(Host *h) {
    memset(h, 0, sizeof *h);
    h->type = has_me() && chance(0.5) ? ModelExchange : CoSimulation;
    int hostile = chance(0.1) ? 1 + (int)below(3) : 0;
#if FMI_VERSION == 3
    if (hostile == 3 && h->type == ModelExchange) hostile = 0;   /* eventModeUsed: CS only */
#endif
    const char *name = hostile == 1 ? (chance(0.5) ? "" : NULL) : "fuzzed";
    const char *token = hostile == 2 ? "{not-the-token}" : INSTANTIATION_TOKEN;
    long before = log_errors;
    n_calls++;
    h->c = instantiate(h->type, name, token, hostile);
    if (hostile) {
        if (h->c) finding(&n_forbidden, "forbidden", "instantiation with hostile arguments (%d) "
                          "accepted", hostile);
        else if (log_errors == before) finding(&n_unlogged, "unlogged", "NULL instance, no message");
        if (h->c) { inst_free(h->c); h->c = NULL; }
        return 0;
    }
    if (!h->c) { finding(&n_refused, "refused", "instantiation: %s", last_message); return 0; }
    h->lifecycle = I_;
    return 1;
}

static void free_host(Host *h) {
    for (int i = 0; i < MAX_BYTES; i++) { free(h->bytes[i]); h->bytes[i] = NULL; }
    if (!h->c) return;
    /* some states are left for freeInstance to free (issue 17, defect 9) */
    for (int i = 0; i < MAX_SAVED; i++) {
        if (h->saved[i].p && chance(0.5)) {
#if FMI_VERSION == 2
            fmi2FreeFMUstate(h->c, &h->saved[i].p);
#else
            fmi3FreeFMUState(h->c, &h->saved[i].p);
#endif
        }
        h->saved[i].p = NULL;
    }
    n_calls++;
#if FMI_VERSION == 2
    fmi2FreeInstance(h->c);
#else
    fmi3FreeInstance(h->c);
#endif
    h->c = NULL;
}

#ifdef STATE_TOKEN_LEN
/* a forger who knows the format: the checksum of the serialized state b, recomputed (format 3
 * covers the header, its checksum field as 0; format 2 only the body) */
static void reseal(uint8_t *b) {
    FMUStateHeader hd;
    memcpy(&hd, b, sizeof hd);
#if STATE_FORMAT_VERSION >= 3
    hd.checksum = 0;
    memcpy(b, &hd, sizeof hd);
    hd.checksum = inst_state_checksum(b);
#else
    hd.checksum = inst_checksum(b + sizeof hd, sizeof(InstanceState));
#endif
    memcpy(b, &hd, sizeof hd);
}
#endif

#ifdef STATE_TOKEN_LEN   /* the glue as hardened for issue 17 (the cases build without) */
/* a serialized state, corrupted as a careless or hostile host would */
static void corrupt(uint8_t *b, size_t *size) {
    const size_t body = sizeof(FMUStateHeader);
    InstanceState *st = (InstanceState *)(void *)(b + body);   /* bytes from malloc: aligned */
    int recompute = 1;
    switch (below(9)) {
    case 0: *size -= 1 + below(64); return;   /* truncated */
    case 1: b[below(sizeof(FMUStateHeader))] ^= (uint8_t)(1 + below(255)); return;   /* header */
    case 2: b[body + below(sizeof(InstanceState))] ^= (uint8_t)(1 + below(255)); recompute = 0; break;
    case 3: for (size_t i = body; i < *size; i++) b[i] = (uint8_t)rnd(); break;   /* random body */
    case 4: ((unsigned char *)st)[offsetof(InstanceState, parametersChanged) + below(3)] =
                (unsigned char)(2 + below(250)); break;
    case 5: { int v = (int)rnd(); memcpy((char *)st + offsetof(InstanceState, state), &v, sizeof v); } break;
    case 6:
#ifdef N_DISCRETISATIONS   /* the plate's step-size cache counters (issue 17, defect 1) */
        { int v = below(2) ? INT_MIN + (int)below(3) : (int)below(40) - 20;
          memcpy((char *)st + offsetof(InstanceState, data) + offsetof(ModelData, nDisc) +
                 (below(2) ? sizeof(int) : 0), &v, sizeof v); }
#endif
        break;
    case 7: { double v = NAN; memcpy((char *)st + offsetof(InstanceState, time), &v, sizeof v); } break;
    default:
        for (int k = 0; k < 4; k++) b[body + below(sizeof(InstanceState))] = (uint8_t)rnd();
        break;
    }
    if (recompute) reseal(b);   /* a forger who knows the format */
}

static int lifecycle_in(const uint8_t *b) {
    int v;
    memcpy(&v, b + sizeof(FMUStateHeader) + offsetof(InstanceState, state), sizeof v);
    return v;
}
static void stop_in(const uint8_t *b, int *defined, double *stop) {
    const InstanceState *st = (const InstanceState *)(const void *)(b + sizeof(FMUStateHeader));
    *defined = ((const unsigned char *)st)[offsetof(InstanceState, stopTimeDefined)];
    memcpy(stop, (const char *)st + offsetof(InstanceState, stopTime), sizeof *stop);
}

/* one random call on h; returns 0 if the instance was freed */
static int random_call(Host *h) {
    Function f;
    if (chance(0.7)) {   /* mostly a call the table allows now */
        int tries = 0;
        do f = (Function)below(N_FUNCTIONS - 1); while (!allowed(h, f) && ++tries < 40);
    } else {
        f = (Function)below(N_FUNCTIONS);
    }
    if (f == F_FREE && !chance(0.1)) f = F_GETREAL;
#if FMI_VERSION == 3
    if (f == F_SETUP) f = F_ENTERINIT;   /* FMI 3 sets the experiment up on entering */
#endif
    ModelInstance *c = h->c;
    int legal = allowed(h, f);
    int valid = 1;          /* arguments the FMU should accept */
    int accept_ok = 1;      /* 0: OK would be forbidden whatever the state */
    int warn_expected = 0;  /* 1: a legal, valid call must answer Warning */
    /* model exchange past stopTime (FMI 2.0.4 section 2.1.6, FMI 3.0.2 section 2.3.2; the
     * FMU's reading, docs/native_fmu.md): advancing the solution (an event, a completed
     * integrator step) is an Error, an evaluation is answered Warning, never OK */
    int past = h->type == ModelExchange && h->stopDefined &&
               c->st.time > h->stop + 1e-9 * fmax(1.0, fabs(h->stop));
    int ok_forbidden = 0;   /* 1: OK is wrong (Warning or Error expected) */
    InstanceState *before = (InstanceState *)malloc(sizeof *before);
    memcpy(before, &c->st, sizeof *before);
    long logged = log_errors;
    int status = 0;
    int newLifecycle = -1;
    unsigned n = below(5) == 0 ? 0 : 1 + below(4);
    unsigned vr[8];
    double dv[8];
    int iv[8];
#if FMI_VERSION == 2
    fmi2Boolean bv[8];
#else
    fmi3Boolean bv[8];
#endif
    const char *sv[8];
    static char longText[4 * STRING_LEN];
    memset(longText, 'x', sizeof longText - 1);
    int nullArrays = chance(0.05) && n > 0;
    VariableType vtype = f == F_GETINT || f == F_SETINT ? TYPE_INTEGER
                       : f == F_GETBOOL || f == F_SETBOOL ? TYPE_BOOLEAN
                       : f == F_GETSTRING || f == F_SETSTRING ? TYPE_STRING : TYPE_REAL;
    for (unsigned i = 0; i < n; i++) {
        vr[i] = pick_vr(vtype);
        if (vr[i] >= N_VARIABLES || VARIABLES[vr[i]].type != vtype) {
#if FMI_VERSION == 3
            if (!(vr[i] == N_VARIABLES && vtype == TYPE_REAL && f == F_GETREAL))
#endif
                valid = 0;
        }
        double typical = vr[i] < N_VARIABLES ? start_of(vr[i]) : 1.0;
        dv[i] = chance(0.8) ? typical : hostile_double(typical);
        iv[i] = chance(0.7) ? (int)typical : (int)rnd();
        int b_ = chance(0.9) ? (int)below(2) : 86;   /* FMI 2: any int; FMI 3: a bool */
        bv[i] = b_;
        unsigned k = below(10);
        sv[i] = k == 0 ? NULL : k == 1 ? longText : k == 2 ? "" : "a";
    }
    if (nullArrays) valid = 0;
    n_calls++;
#if FMI_VERSION == 2
    fmi2Component C = (fmi2Component)c;
#else
    fmi3Instance C = (fmi3Instance)c;
#endif
    const unsigned *VR = nullArrays ? NULL : vr;
    switch (f) {
    case F_SETDEBUG: {
        const char *cats[2] = {"logEvents", chance(0.2) ? "noSuchCategory" : "logStatusError"};
        unsigned k = below(3);
#if FMI_VERSION == 2
        status = fmi2SetDebugLogging(C, chance(0.5), k, cats);
#else
        status = fmi3SetDebugLogging(C, chance(0.5), k, cats);
#endif
        if (k == 2 && cats[1][0] == 'n') valid = 0;
        break;
    }
    case F_SETUP:
    case F_ENTERINIT: {
        double start = chance(0.9) ? 0.0 : hostile_double(0.5);
        int stopDefined = chance(0.4);
        double stop = chance(0.8) ? 0.002 + 0.01 * uniform() : hostile_double(0.01);
        if (!isfinite(start) || (stopDefined && !(isfinite(stop) && stop >= start))) valid = 0;
#if FMI_VERSION == 2
        if (f == F_SETUP) {
            status = fmi2SetupExperiment(C, chance(0.5), 1e-6, start, stopDefined, stop);
        } else {
            status = fmi2EnterInitializationMode(C);
            valid = 1;
            newLifecycle = N_;
        }
        if (f == F_SETUP && OKISH(status)) { h->stopDefined = stopDefined; h->stop = stop; }
#else
        status = fmi3EnterInitializationMode(C, chance(0.5), 1e-6, start, stopDefined, stop);
        newLifecycle = N_;
        if (OKISH(status)) { h->stopDefined = stopDefined; h->stop = stop; }
#endif
        break;
    }
    case F_EXITINIT:
#if FMI_VERSION == 2
        status = fmi2ExitInitializationMode(C);
#else
        status = fmi3ExitInitializationMode(C);
#endif
        valid = 0;   /* may fail on invalid parameters or inputs the fuzzer set */
        newLifecycle = h->type == CoSimulation ? S_ : E_;
        break;
    case F_TERMINATE:
#if FMI_VERSION == 2
        status = fmi2Terminate(C);
#else
        status = fmi3Terminate(C);
#endif
        newLifecycle = T_;
        break;
    case F_RESET:
#if FMI_VERSION == 2
        status = fmi2Reset(C);
#else
        status = fmi3Reset(C);
#endif
        newLifecycle = I_;
        if (OKISH(status)) h->stopDefined = 0;
        break;
    case F_GETREAL:
        ok_forbidden = past && n > 0;
#if FMI_VERSION == 2
        status = fmi2GetReal(C, VR, n, nullArrays ? NULL : dv);
#else
        status = fmi3GetFloat64(C, VR, n, nullArrays ? NULL : dv, n);
#endif
        if (status == 0)   /* a value the FMU computed; what the host set is read back as set */
            for (unsigned i = 0; i < n; i++)
                if (!isfinite(dv[i]) && vr[i] < N_VARIABLES &&
                    VARIABLES[vr[i]].causality != CAUSALITY_INPUT &&
                    VARIABLES[vr[i]].causality != CAUSALITY_PARAMETER)
                    finding(&n_nonfinite, "nonfinite", "%s of vr %u gave %g with OK",
                            RULES[f].name, vr[i], dv[i]);
        break;
    case F_GETINT:
#if FMI_VERSION == 2
        status = fmi2GetInteger(C, VR, n, nullArrays ? NULL : iv);
#else
        status = fmi3GetInt32(C, VR, n, nullArrays ? NULL : iv, n);
#endif
        break;
    case F_GETBOOL:
#if FMI_VERSION == 2
        status = fmi2GetBoolean(C, VR, n, nullArrays ? NULL : bv);
#else
        status = fmi3GetBoolean(C, VR, n, nullArrays ? NULL : bv, n);
#endif
        break;
    case F_GETSTRING:
#if FMI_VERSION == 2
        status = fmi2GetString(C, VR, n, nullArrays ? NULL : sv);
#else
        status = fmi3GetString(C, VR, n, nullArrays ? NULL : sv, n);
#endif
        break;
    case F_SETREAL: case F_SETINT: case F_SETBOOL: case F_SETSTRING:
        for (unsigned i = 0; i < n; i++) {
            if (!may_set(h, vr[i], vtype)) accept_ok = 0;
            if (f == F_SETSTRING && (!sv[i] || strlen(sv[i]) >= STRING_LEN)) valid = 0;
        }
#if FMI_VERSION == 2
        if (f == F_SETREAL) status = fmi2SetReal(C, VR, n, nullArrays ? NULL : dv);
        else if (f == F_SETINT) status = fmi2SetInteger(C, VR, n, nullArrays ? NULL : iv);
        else if (f == F_SETBOOL) status = fmi2SetBoolean(C, VR, n, nullArrays ? NULL : bv);
        else status = fmi2SetString(C, VR, n, nullArrays ? NULL : sv);
#else
        if (f == F_SETREAL) status = fmi3SetFloat64(C, VR, n, nullArrays ? NULL : dv, n);
        else if (f == F_SETINT) status = fmi3SetInt32(C, VR, n, nullArrays ? NULL : iv, n);
        else if (f == F_SETBOOL) status = fmi3SetBoolean(C, VR, n, nullArrays ? NULL : bv, n);
        else status = fmi3SetString(C, VR, n, nullArrays ? NULL : sv, n);
#endif
        if (!accept_ok) valid = 0;
        break;
    case F_GETSTATE: {
        unsigned k = below(MAX_SAVED);
#if FMI_VERSION == 2
        status = fmi2GetFMUstate(C, &h->saved[k].p);
#else
        status = fmi3GetFMUState(C, &h->saved[k].p);
#endif
        if (OKISH(status)) {
            h->saved[k].lifecycle = h->lifecycle;
            h->saved[k].stopDefined = h->stopDefined;
            h->saved[k].stop = h->stop;
        }
        break;
    }
    case F_SETSTATE: {
        unsigned k = below(MAX_SAVED);
        if (!h->saved[k].p) valid = 0;
#if FMI_VERSION == 2
        status = fmi2SetFMUstate(C, h->saved[k].p);
#else
        status = fmi3SetFMUState(C, h->saved[k].p);
#endif
        if (OKISH(status) && h->saved[k].p) {
            newLifecycle = h->saved[k].lifecycle;
            h->stopDefined = h->saved[k].stopDefined;
            h->stop = h->saved[k].stop;
        }
        break;
    }
    case F_FREESTATE: {
        unsigned k = below(MAX_SAVED);
#if FMI_VERSION == 2
        status = fmi2FreeFMUstate(C, &h->saved[k].p);
#else
        status = fmi3FreeFMUState(C, &h->saved[k].p);
#endif
        break;
    }
    case F_SERIALIZE: {
        unsigned k = below(MAX_SAVED), j = below(MAX_BYTES);
        size_t size = 0;
        if (!h->saved[k].p) valid = 0;
#if FMI_VERSION == 2
        status = fmi2SerializedFMUstateSize(C, h->saved[k].p, &size);
#else
        status = fmi3SerializedFMUStateSize(C, h->saved[k].p, &size);
#endif
        if (status != 0) break;
        size_t asked = chance(0.9) ? size : size + below(3) - 1;
        if (asked != size) valid = 0;
        free(h->bytes[j]);
        h->bytes[j] = (uint8_t *)malloc(asked + 1);
        h->size[j] = asked;
#if FMI_VERSION == 2
        status = fmi2SerializeFMUstate(C, h->saved[k].p, (fmi2Byte *)h->bytes[j], asked);
#else
        status = fmi3SerializeFMUState(C, h->saved[k].p, h->bytes[j], asked);
#endif
        if (status != 0) { free(h->bytes[j]); h->bytes[j] = NULL; }
        break;
    }
    case F_DESERIALIZE: {
        unsigned j = below(MAX_BYTES), k = below(MAX_SAVED);
        if (!h->bytes[j]) { valid = 0; break; }
        size_t size = h->size[j];
        uint8_t *b = (uint8_t *)malloc(size + 1);
        memcpy(b, h->bytes[j], size);
        int forged = chance(0.5);
        if (forged) corrupt(b, &size);
        void *old = h->saved[k].p;
        if (old) {   /* FMI: the state is replaced, the old one freed by the host */
#if FMI_VERSION == 2
            fmi2FreeFMUstate(C, &h->saved[k].p);
#else
            fmi3FreeFMUState(C, &h->saved[k].p);
#endif
        }
#if FMI_VERSION == 2
        status = fmi2DeSerializeFMUstate(C, (const fmi2Byte *)b, size, &h->saved[k].p);
#else
        status = fmi3DeserializeFMUState(C, b, size, &h->saved[k].p);
#endif
        n_states_deserialized++;
        if (forged) {
            if (OKISH(status)) n_forged_accepted++;
            else n_forged_refused++;
            valid = 0;
        }
        if (OKISH(status)) {
            h->saved[k].lifecycle = lifecycle_in(b);
            stop_in(b, &h->saved[k].stopDefined, &h->saved[k].stop);
            int ok = h->saved[k].lifecycle & (I_ | N_ | T_ | (h->type == CoSimulation ? S_ : E_ | C_));
            if (!ok || (h->saved[k].lifecycle & (h->saved[k].lifecycle - 1)))
                finding(&n_forbidden, "forbidden", "deserialized a state in lifecycle %d",
                        h->saved[k].lifecycle);
        }
        free(b);
        break;
    }
    case F_DIRDER: case F_ADJDER: {
        unsigned nk = 1 + below(3);
        unsigned kvr[4];
        for (unsigned i = 0; i < nk; i++) kvr[i] = pick_vr(TYPE_REAL);
        double seed[8] = {1, 0.5, -1, 2, 1, 1, 1, 1}, sens[8];
#if FMI_VERSION == 2
        if (f == F_ADJDER) { status = 3; valid = 0; break; }
#endif
        valid = 0;   /* the pairs are random: many are not defined */
#if FMI_VERSION == 2
        status = fmi2GetDirectionalDerivative(C, VR, n, kvr, nk, seed, sens);
#else
        if (f == F_DIRDER)
            status = fmi3GetDirectionalDerivative(C, VR, n, kvr, nk, seed, nk, sens, n);
        else
            status = fmi3GetAdjointDerivative(C, VR, n, kvr, nk, seed, n, sens, nk);
#endif
        if (status == 0)
            for (unsigned i = 0; i < (f == F_DIRDER ? n : nk); i++)
                if (!isfinite(sens[i]))
                    finding(&n_nonfinite, "nonfinite", "derivative %u = %g with OK", i, sens[i]);
        break;
    }
    case F_ENTEREVENT:
        if (past) accept_ok = 0;
#if FMI_VERSION == 2
        status = fmi2EnterEventMode(C);
#else
        status = fmi3EnterEventMode(C);
#endif
        newLifecycle = E_;
        break;
    case F_NEWDISCRETE: {
#if FMI_VERSION == 2
        fmi2EventInfo info;
        status = fmi2NewDiscreteStates(C, &info);
#else
        fmi3Boolean a, b2, d, e, g;
        fmi3Float64 t;
        status = fmi3UpdateDiscreteStates(C, &a, &b2, &d, &e, &g, &t);
#endif
        break;
    }
    case F_ENTERCT:
#if FMI_VERSION == 2
        status = fmi2EnterContinuousTimeMode(C);
#else
        status = fmi3EnterContinuousTimeMode(C);
#endif
        newLifecycle = C_;
        break;
    case F_COMPLETED: {
        if (past) accept_ok = 0;
#if FMI_VERSION == 2
        fmi2Boolean a, b2;
        status = fmi2CompletedIntegratorStep(C, fmi2True, &a, &b2);
#else
        fmi3Boolean a, b2;
        status = fmi3CompletedIntegratorStep(C, fmi3True, &a, &b2);
#endif
        break;
    }
    case F_SETTIME: {
        double t = chance(0.8) ? c->st.time + 1e-3 * uniform() : hostile_double(0.01);
        if (!isfinite(t)) valid = 0;
        if (h->stopDefined && t > h->stop + 1e-9 * fmax(1.0, fabs(h->stop))) warn_expected = 1;
#if FMI_VERSION == 2
        status = fmi2SetTime(C, t);
#else
        status = fmi3SetTime(C, t);
#endif
        break;
    }
    case F_SETSTATES: {
        size_t nx = chance(0.9) ? N_STATES : below(8);
        double x[8];
        for (size_t i = 0; i < 8; i++) x[i] = chance(0.9) ? 1e-3 * (uniform() - 0.5) : hostile_double(1e-3);
        valid = 0;
#if FMI_VERSION == 2
        status = fmi2SetContinuousStates(C, x, nx);
#else
        status = fmi3SetContinuousStates(C, x, nx);
#endif
        break;
    }
    case F_GETINDICATORS: case F_GETSTATES: case F_GETDERIVATIVES: case F_GETNOMINALS: {
        size_t nx = chance(0.9) ? (f == F_GETINDICATORS ? 0 : N_STATES) : below(8);
        double x[8];
        valid = 0;
        ok_forbidden = past && f == F_GETDERIVATIVES && nx > 0;
#if FMI_VERSION == 2
        if (f == F_GETINDICATORS) status = fmi2GetEventIndicators(C, x, nx);
        else if (f == F_GETSTATES) status = fmi2GetContinuousStates(C, x, nx);
        else if (f == F_GETDERIVATIVES) status = fmi2GetDerivatives(C, x, nx);
        else status = fmi2GetNominalsOfContinuousStates(C, x, nx);
#else
        if (f == F_GETINDICATORS) status = fmi3GetEventIndicators(C, x, nx);
        else if (f == F_GETSTATES) status = fmi3GetContinuousStates(C, x, nx);
        else if (f == F_GETDERIVATIVES) status = fmi3GetContinuousStateDerivatives(C, x, nx);
        else status = fmi3GetNominalsOfContinuousStates(C, x, nx);
#endif
        if (status == 0)
            for (size_t i = 0; i < nx && f != F_GETINDICATORS; i++)
                if (!isfinite(x[i]))
                    finding(&n_nonfinite, "nonfinite", "%s[%zu] = %g with OK", RULES[f].name, i, x[i]);
        break;
    }
    case F_DOSTEP: {
        static const double steps[] = {1e-3, 1e-3, 1e-3, 5e-4, 2e-3, 1e-4};
        double t = chance(0.95) ? c->st.time : c->st.time + hostile_double(1.0);
        double dt = chance(0.9) ? steps[below(6)] : hostile_double(1e-3);
        if (!(dt > 0) || !isfinite(dt) || t != c->st.time) valid = 0;
        if (h->stopDefined && isfinite(t + dt) && t + dt > h->stop + 1e-9 * fmax(1.0, fabs(h->stop)))
            accept_ok = 0;
        valid = 0;   /* inputs and parameters may be hostile */
#if FMI_VERSION == 2
        status = fmi2DoStep(C, t, dt, fmi2False);
#else
        fmi3Boolean a, b2, d;
        fmi3Float64 last;
        status = fmi3DoStep(C, t, dt, fmi3False, &a, &b2, &d, &last);
#endif
        break;
    }
    case F_GETSTATUS: {
#if FMI_VERSION == 2
        fmi2Real r;
        fmi2Boolean b2;
        status = chance(0.5) ? fmi2GetRealStatus(C, fmi2LastSuccessfulTime, &r)
                             : fmi2GetBooleanStatus(C, fmi2Terminated, &b2);
#else
        status = 3;
#endif
        break;
    }
    case F_UNSUPPORTED: {
        valid = 0;
        accept_ok = 0;
#if FMI_VERSION == 2
        status = fmi2CancelStep(C);
#else
        status = chance(0.5) ? fmi3EnterConfigurationMode(C) : fmi3EnterStepMode(C);
#endif
        break;
    }
    case F_FREE:
        free(before);
        free_host(h);
        return 0;
    case N_FUNCTIONS: break;
    }
    /* judge */
    if (ok_forbidden && status == 0)
        finding(&n_forbidden, "forbidden", "%s past stopTime answered OK", RULES[f].name);
    if (warn_expected && legal && valid && status != 1)
        finding(&n_forbidden, "forbidden", "%s past stopTime answered %d (Warning expected)",
                RULES[f].name, status);
    if (OKISH(status)) {
        if (!legal || !accept_ok)
            finding(&n_forbidden, "forbidden", "%s in state %d answered %d", RULES[f].name,
                    h->lifecycle, status);
        if (newLifecycle >= 0) h->lifecycle = newLifecycle;
    } else {
        n_errors++;
        if (status == 3 && log_errors == logged &&
            !(f == F_ADJDER && FMI_VERSION == 2) && !(f == F_GETSTATUS && FMI_VERSION == 3))
            finding(&n_unlogged, "unlogged", "%s answered Error with no message", RULES[f].name);
        if (legal && valid && accept_ok)
            finding(&n_refused, "refused", "%s in state %d: %s", RULES[f].name, h->lifecycle,
                    last_message);
        InstanceState *after = (InstanceState *)malloc(sizeof *after);
        memcpy(after, &c->st, sizeof *after);
        InstanceState *a = (InstanceState *)malloc(sizeof *a);
        memcpy(a, settled(c, before), sizeof *a);
        InstanceState *b = settled(c, after);
        if (memcmp(a, b, sizeof *a) != 0) {
            size_t off = 0;
            while (((unsigned char *)a)[off] == ((unsigned char *)b)[off]) off++;
            finding(&n_changed, "changed", "%s answered Error but changed the instance state "
                    "(first difference at byte %zu of %zu): %s", RULES[f].name, off, sizeof *a,
                    last_message);
        }
        free(a);
        free(after);
    }
    if ((int)c->st.state != h->lifecycle)
        finding(&n_mismatch, "mismatch", "after %s (status %d) the FMU is in state %d, the table "
                "says %d", RULES[f].name, status, (int)c->st.state, h->lifecycle);
    h->lifecycle = (int)c->st.state;   /* follow the FMU, so that one finding is one finding */
    free(before);
    return 1;
}

static void print_counters(void) {
    printf("sequences %ld\ncalls %ld\nerrors %ld\nforbidden %ld\nchanged %ld\nunlogged %ld\n"
           "nonfinite %ld\nmismatch %ld\nrefused %ld\ndeserialized %ld\nforged_refused %ld\n"
           "forged_accepted %ld\n", n_sequences, n_calls, n_errors, n_forbidden, n_changed,
           n_unlogged, n_nonfinite, n_mismatch, n_refused, n_states_deserialized,
           n_forged_refused, n_forged_accepted);
}

static int fuzz(uint64_t seed, long nseq) {
    rng_state = seed * 0x9E3779B97F4A7C15ull + 1;
    size_t heap0 = 0, heapMax = 0, heapLast = 0;
    for (long q = 0; q < nseq; q++) {
        n_sequences = q + 1;
        Host hosts[3];
        int nh = 1 + (int)below(3);
        for (int i = 0; i < nh; i++) new_host(&hosts[i]);
        int len = 10 + (int)below(60);
        for (int k = 0; k < len; k++) {
            Host *h = &hosts[below(nh)];
            if (!h->c) continue;
            random_call(h);
        }
        for (int i = 0; i < nh; i++) free_host(&hosts[i]);
        if ((q + 1) % 1000 == 0) {   /* every instance freed: the live heap is the baseline */
            size_t now = __sanitizer_get_current_allocated_bytes();
            if (q + 1 == 1000) heap0 = now;
            if (now > heapMax) heapMax = now;
            heapLast = now;
        }
    }
    print_counters();
    printf("heap_first %zu\nheap_max %zu\nheap_last %zu\n", heap0, heapMax, heapLast);
    long bad = n_forbidden + n_changed + n_unlogged + n_nonfinite + n_mismatch;
    int heapGrew = heap0 && heapMax > heap0 + 65536;
    if (heapGrew) fprintf(stderr, "fuzz: the live heap grew from %zu to %zu bytes\n", heap0, heapMax);
    return bad || heapGrew ? 3 : 0;
}

#endif

/* ---- regression cases of issue 17 ----------------------------------------------------------- */
static int failures;
static void expect(int ok, const char *what) {
    printf("%s %s\n", ok ? "PASS" : "FAIL", what);
    if (!ok) failures++;
}

static unsigned vr_of(const char *name) {
    for (unsigned vr = 0; vr < N_VARIABLES; vr++)
        if (!strcmp(VARIABLES[vr].name, name)) return vr;
    fprintf(stderr, "no variable %s\n", name);
    exit(2);
}

/* the first variable of a causality and type (N_VARIABLES if none) */
static unsigned first_of(VariableCausality causality, VariableType type) {
    for (unsigned vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLES[vr].causality == causality && VARIABLES[vr].type == type) return vr;
    return N_VARIABLES;
}

static ModelInstance *started(InterfaceType type, int stopDefined, double stop) {
    ModelInstance *c = instantiate(type, "case", INSTANTIATION_TOKEN, 0);
    if (!c) { fprintf(stderr, "instantiation failed\n"); exit(2); }
#if FMI_VERSION == 2
    fmi2SetupExperiment(c, fmi2False, 0, 0.0, stopDefined, stop);
    fmi2EnterInitializationMode(c);
    if (fmi2ExitInitializationMode(c) != fmi2OK) { fprintf(stderr, "exit init failed\n"); exit(2); }
#else
    fmi3EnterInitializationMode(c, fmi3False, 0, 0.0, stopDefined, stop);
    if (fmi3ExitInitializationMode(c) != fmi3OK) { fprintf(stderr, "exit init failed\n"); exit(2); }
#endif
    return c;
}

static int do_step(ModelInstance *c, double t, double dt) {
#if FMI_VERSION == 2
    return fmi2DoStep(c, t, dt, fmi2False);
#else
    fmi3Boolean a, b, d;
    fmi3Float64 last;
    return fmi3DoStep(c, t, dt, fmi3False, &a, &b, &d, &last);
#endif
}

static int get_real(ModelInstance *c, unsigned vr, double *v) {
#if FMI_VERSION == 2
    return fmi2GetReal(c, &vr, 1, v);
#else
    return fmi3GetFloat64(c, &vr, 1, v, 1);
#endif
}

static int set_reals(ModelInstance *c, const unsigned *vr, size_t n, const double *v) {
#if FMI_VERSION == 2
    return fmi2SetReal(c, vr, n, v);
#else
    return fmi3SetFloat64(c, vr, n, v, n);
#endif
}

static void free_instance(ModelInstance *c) {
#if FMI_VERSION == 2
    fmi2FreeInstance(c);
#else
    fmi3FreeInstance(c);
#endif
}

/* a serialized state of c, corrupted by edit(), deserialized and set: must be refused with a
 * message and leave c as it was */
static void tampered_state(ModelInstance *c, const char *what, void (*edit)(InstanceState *)) {
    void *s = NULL;
    size_t size = 0;
#if FMI_VERSION == 2
    fmi2GetFMUstate(c, &s);
    fmi2SerializedFMUstateSize(c, s, &size);
#else
    fmi3GetFMUState(c, &s);
    fmi3SerializedFMUStateSize(c, s, &size);
#endif
    uint8_t *b = (uint8_t *)malloc(size);
#if FMI_VERSION == 2
    fmi2SerializeFMUstate(c, s, (fmi2Byte *)b, size);
#else
    fmi3SerializeFMUState(c, s, b, size);
#endif
    edit((InstanceState *)(void *)(b + size - sizeof(InstanceState)));
#ifdef STATE_TOKEN_LEN
    reseal(b);   /* the forger recomputes the checksum of this format */
#endif
    InstanceState *keep = (InstanceState *)malloc(sizeof *keep);
    memcpy(keep, &c->st, sizeof *keep);
    long logged = log_errors;
    void *t = NULL;
#if FMI_VERSION == 2
    int st = fmi2DeSerializeFMUstate(c, (const fmi2Byte *)b, size, &t);
    if (st == fmi2OK) st = fmi2SetFMUstate(c, t);
#else
    int st = fmi3DeserializeFMUState(c, b, size, &t);
    if (st == fmi3OK) st = fmi3SetFMUState(c, t);
#endif
    char msg[200];
    snprintf(msg, sizeof msg, "%s: refused", what);
    expect(st == 3, msg);
    snprintf(msg, sizeof msg, "%s: reason logged", what);
    expect(log_errors > logged, msg);
    snprintf(msg, sizeof msg, "%s: instance unchanged", what);
    expect(memcmp(keep, &c->st, sizeof *keep) == 0, msg);
    if (st != 3) {   /* accepted: what a step does with it (ASan reports an overflow) */
        do_step(c, c->st.time, 3.7e-4);
        do_step(c, c->st.time, 4.1e-4);
    }
    free(keep);
    free(b);
}

#ifdef N_DISCRETISATIONS
static void big_ndisc(InstanceState *st) { st->data.nDisc = 70; }
static void min_ndisc(InstanceState *st) { st->data.nDisc = INT_MIN; st->data.nextDisc = INT_MIN; }
static void bad_next(InstanceState *st) { st->data.nDisc = 8; st->data.nextDisc = 9; }
#endif
static void bad_bool(InstanceState *st) { ((unsigned char *)st)[offsetof(InstanceState, dirty)] = 86; }
static void bad_lifecycle(InstanceState *st) { int v = 12345; memcpy(&st->state, &v, sizeof v); }
static void random_body(InstanceState *st) {
    for (size_t i = 0; i < sizeof *st; i++) ((uint8_t *)st)[i] = (uint8_t)rnd();
}
/* ---- helpers of the cases of issue 33 (findings 3, 7, 8, 9, 12) ------------------------------ */
#include <signal.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

/* a call past its time limit: the case fails at once (SIGALRM) instead of hanging */
static void watchdog_fired(int sig) {
    (void)sig;
    static const char msg[] = "FAIL a call ran past its time limit\n";
    if (write(1, msg, sizeof msg - 1) < 0) _exit(4);
    _exit(3);
}

static void watchdog(double seconds) {   /* 0: off */
    struct itimerval t;
    memset(&t, 0, sizeof t);
    t.it_value.tv_sec = (time_t)seconds;
    t.it_value.tv_usec = (suseconds_t)((seconds - floor(seconds)) * 1e6);
    signal(SIGALRM, watchdog_fired);
    setitimer(ITIMER_REAL, &t, NULL);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int set_bool(ModelInstance *c, unsigned vr, int on) {
#if FMI_VERSION == 2
    fmi2Boolean b = on ? fmi2True : fmi2False;
    return fmi2SetBoolean(c, &vr, 1, &b);
#else
    fmi3Boolean b = on ? fmi3True : fmi3False;
    return fmi3SetBoolean(c, &vr, 1, &b, 1);
#endif
}

static int has_var(const char *name) {
    for (unsigned vr = 0; vr < N_VARIABLES; vr++)
        if (!strcmp(VARIABLES[vr].name, name)) return 1;
    return 0;
}

/* an instance with the parameter `unilateral` as given and the named inputs set in
 * Instantiated (start_on_inputs too when asked), in initialization mode (init) or after it */
static ModelInstance *prepared(InterfaceType type, int unilateral, int soi, const char *const *names,
                               const double *values, int n, int init) {
    ModelInstance *c = instantiate(type, "case", INSTANTIATION_TOKEN, 0);
    if (!c) { fprintf(stderr, "instantiation failed\n"); exit(2); }
    if (has_var("unilateral")) set_bool(c, vr_of("unilateral"), unilateral);
    if (soi) set_bool(c, vr_of("start_on_inputs"), 1);
    for (int i = 0; i < n; i++) {
        unsigned vr = vr_of(names[i]);
        set_reals(c, &vr, 1, &values[i]);
    }
#if FMI_VERSION == 2
    fmi2SetupExperiment(c, fmi2False, 0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    if (!init && fmi2ExitInitializationMode(c) != fmi2OK) { fprintf(stderr, "exit init failed\n"); exit(2); }
#else
    fmi3EnterInitializationMode(c, fmi3False, 0, 0.0, fmi3False, 0);
    if (!init && fmi3ExitInitializationMode(c) != fmi3OK) { fprintf(stderr, "exit init failed\n"); exit(2); }
#endif
    return c;
}

/* the inputs of the long-step case: a drop under one support and a slow rise under another
 * (the plate then rests on three supports and tilts), a rail drop and a slow rail ramp */
#ifdef CONTACT_SETS
static const char *const LONG_INPUTS[] = {"h1", "h2", "dh3"};
static const double LONG_VALUES[] = {-0.01, 0.002, 1e-7};
#define RAMPED "h3"
#else
static const char *const LONG_INPUTS[] = {"r_L", "dr_R"};
static const double LONG_VALUES[] = {-3e-4, 1e-7};
#define RAMPED "r_R"
#endif
#define N_LONG ((int)(sizeof LONG_VALUES / sizeof LONG_VALUES[0]))
#define RAMP_RATE 1e-7

/* the ramped input where its first-order hold says at time t (a host that follows the ramp:
 * no jump at the communication point) */
static void ramp_to(ModelInstance *c, double t) {
    unsigned vr = vr_of(RAMPED);
    double v = RAMP_RATE * t;
    set_reals(c, &vr, 1, &v);
}

/* every Real output of a and b agrees to 1e-9 relative and absolute (an acceleration that
 * is 0 shows the rounding of forces of 1e7 N) */
static int outputs_agree(ModelInstance *a, ModelInstance *b, char *worst, size_t len) {
    int ok = 1;
    double bad = 0.0;
    snprintf(worst, len, "all agree");
    for (unsigned vr = 0; vr < N_VARIABLES; vr++) {
        if (VARIABLES[vr].causality != CAUSALITY_OUTPUT || VARIABLES[vr].type != TYPE_REAL) continue;
        double ya, yb;
        get_real(a, vr, &ya);
        get_real(b, vr, &yb);
        double err = fabs(ya - yb) / (1e-9 + 1e-9 * fmax(fabs(ya), fabs(yb)));
        if (!(err <= 1.0)) {
            ok = 0;
            if (!(err <= bad)) {
                bad = err;
                snprintf(worst, len, "%s: %.17g against %.17g", VARIABLES[vr].name, ya, yb);
            }
        }
    }
    return ok;
}

/* ---- finite differences of the FMU's own outputs (issue 33 findings 7, 8, 9) ----------------- */
static int directional(ModelInstance *c, unsigned unk, unsigned kn, double *d) {
    double seed = 1.0;
#if FMI_VERSION == 2
    return fmi2GetDirectionalDerivative(c, &unk, 1, &kn, 1, &seed, d);
#else
    return fmi3GetDirectionalDerivative(c, &unk, 1, &kn, 1, &seed, 1, d, 1);
#endif
}

static int get_states(ModelInstance *c, double *x) {
#if FMI_VERSION == 2
    return fmi2GetContinuousStates(c, x, N_STATES);
#else
    return fmi3GetContinuousStates(c, x, N_STATES);
#endif
}

static int set_states(ModelInstance *c, const double *x) {
#if FMI_VERSION == 2
    return fmi2SetContinuousStates(c, x, N_STATES);
#else
    return fmi3SetContinuousStates(c, x, N_STATES);
#endif
}

static int get_bool(ModelInstance *c, unsigned vr) {
#if FMI_VERSION == 2
    fmi2Boolean b = fmi2False;
    fmi2GetBoolean(c, &vr, 1, &b);
#else
    fmi3Boolean b = fmi3False;
    fmi3GetBoolean(c, &vr, 1, &b, 1);
#endif
    return b != 0;
}

/* the contact state the outputs show (Boolean outputs contact*), one bit per support/wheel */
static int contact_bits(ModelInstance *c) {
    int bits = 0, n = 0;
    for (unsigned vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLES[vr].type == TYPE_BOOLEAN && !strncmp(VARIABLES[vr].name, "contact", 7) &&
            strcmp(VARIABLES[vr].name, "contact_lost"))
            bits |= get_bool(c, vr) << n++;
    return bits;
}

#define FD_MAX 160
typedef struct { unsigned vr[FD_MAX]; int n; } VrList;

/* the unknowns the standard defines now: Real outputs (they hold the state derivatives), in
 * initialization mode also the calculated parameters (FMI 2.0.4 section 2.1.9, FMI 3.0.2
 * section 2.2.11: InitialUnknowns, Outputs, Derivatives) */
static VrList unknowns_now(ModelInstance *c) {
    VrList l = {{0}, 0};
    for (unsigned vr = 0; vr < N_VARIABLES && l.n < FD_MAX; vr++) {
        const VariableInfo *v = &VARIABLES[vr];
        if (v->type != TYPE_REAL) continue;
        if (v->causality == CAUSALITY_OUTPUT ||
            (c->st.state == StateInitializationMode && v->causality == CAUSALITY_CALCULATED_PARAMETER))
            l.vr[l.n++] = vr;
    }
    return l;
}

/* the knowns: Real inputs; in model exchange outside initialization the continuous states */
static VrList knowns_now(ModelInstance *c) {
    VrList l = {{0}, 0};
    for (unsigned vr = 0; vr < N_VARIABLES && l.n < FD_MAX; vr++)
        if (VARIABLES[vr].type == TYPE_REAL && VARIABLES[vr].causality == CAUSALITY_INPUT)
            l.vr[l.n++] = vr;
    if (c->type == ModelExchange && c->st.state != StateInitializationMode)
        for (int k = 0; k < N_STATES; k++) l.vr[l.n++] = STATE_VR[k];
    return l;
}

/* the value of known k set to v (an input by SetReal, a state by SetContinuousStates) */
static void set_known(ModelInstance *c, unsigned kn, double v) {
    for (int k = 0; k < N_STATES; k++)
        if (STATE_VR[k] == kn && VARIABLES[kn].causality != CAUSALITY_INPUT) {
            double x[N_STATES > 0 ? N_STATES : 1];
            get_states(c, x);
            x[k] = v;
            set_states(c, x);
            return;
        }
    set_reals(c, &kn, 1, &v);
}

/* Every (unknown, known) pair: the FMU's directional derivative (answered OK) against central
 * differences of its own GetReal outputs, the instance restored (Get/SetFMUState) between the
 * evaluations. A kink (the two one-sided differences disagree): the derivative must be the
 * one-sided difference of the side whose contact state is the current one (either side where
 * both keep it, as at the damper-jump rule's kink). */
static void check_fd(ModelInstance *c, const char *what) {
    VrList unk = unknowns_now(c), kn = knowns_now(c);
    void *saved = NULL;
#if FMI_VERSION == 2
    fmi2GetFMUstate(c, &saved);
#else
    fmi3GetFMUState(c, &saved);
#endif
    static double y0[FD_MAX], yp[FD_MAX], ym[FD_MAX];
    int pairs = 0, kinks = 0, bad = 0, refused = 0;
    const int bits0 = contact_bits(c);
    for (int i = 0; i < unk.n; i++) get_real(c, unk.vr[i], &y0[i]);
    for (int k = 0; k < kn.n; k++) {
        double x;
        get_real(c, kn.vr[k], &x);
        const double h = 1e-6 * (1.0 + fabs(x));
        set_known(c, kn.vr[k], x + h);
        for (int i = 0; i < unk.n; i++) get_real(c, unk.vr[i], &yp[i]);
        const int bitsp = contact_bits(c);
#if FMI_VERSION == 2
        fmi2SetFMUstate(c, saved);
#else
        fmi3SetFMUState(c, saved);
#endif
        set_known(c, kn.vr[k], x - h);
        for (int i = 0; i < unk.n; i++) get_real(c, unk.vr[i], &ym[i]);
        const int bitsm = contact_bits(c);
#if FMI_VERSION == 2
        fmi2SetFMUstate(c, saved);
#else
        fmi3SetFMUState(c, saved);
#endif
        for (int i = 0; i < unk.n; i++) {
            double d = NAN;
            pairs++;
            if (directional(c, unk.vr[i], kn.vr[k], &d) != 0) {
                if (refused++ < 4)
                    printf("  refused: d %s / d %s\n", VARIABLES[unk.vr[i]].name, VARIABLES[kn.vr[k]].name);
                continue;
            }
            const double fwd = (yp[i] - y0[i]) / h, bwd = (y0[i] - ym[i]) / h;
            const double cen = (yp[i] - ym[i]) / (2 * h);
            /* rounding: of the outputs themselves, and of the forces behind an acceleration that
             * should be 0 (1e-13 m/s^2 over a step of 1e-6 of a unit) */
            const double noise = 1e-12 * (fabs(y0[i]) + fabs(yp[i]) + fabs(ym[i])) / h + 1e-5;
            const double tol = 1e-6 * (fabs(fwd) + fabs(bwd)) + noise;
            int ok;
            if (fabs(fwd - bwd) <= tol) {
                ok = fabs(d - cen) <= tol;
            } else {   /* a kink: the current contact state's side */
                kinks++;
                const int okf = fabs(d - fwd) <= tol, okb = fabs(d - bwd) <= tol;
                if (bitsp == bits0 && bitsm != bits0) ok = okf;
                else if (bitsm == bits0 && bitsp != bits0) ok = okb;
                else ok = okf || okb;
            }
            if (!ok && bad++ < 6)
                printf("  d %s / d %s = %.12g; finite differences %.12g (+ %.12g, - %.12g)\n",
                       VARIABLES[unk.vr[i]].name, VARIABLES[kn.vr[k]].name, d, cen, fwd, bwd);
        }
    }
#if FMI_VERSION == 2
    fmi2FreeFMUstate(c, &saved);
#else
    fmi3FreeFMUState(c, &saved);
#endif
    char msg[300];
    snprintf(msg, sizeof msg, "%s: %d pairs against finite differences (%d at a kink), %d refused, "
             "%d wrong", what, pairs, kinks, refused, bad);
    expect(pairs > 0 && refused == 0 && bad == 0, msg);
}

/* model exchange: the initial event iteration, then continuous-time mode */
static void to_continuous_time(ModelInstance *c) {
#if FMI_VERSION == 2
    fmi2EventInfo info;
    do {
        memset(&info, 0, sizeof info);
        fmi2NewDiscreteStates(c, &info);
    } while (info.newDiscreteStatesNeeded);
    fmi2EnterContinuousTimeMode(c);
#else
    fmi3Boolean need = fmi3True, term, nom, val, next;
    fmi3Float64 tn;
    while (need) fmi3UpdateDiscreteStates(c, &need, &term, &nom, &val, &next, &tn);
    fmi3EnterContinuousTimeMode(c);
#endif
}

/* an input that opens one support (wheel) from t0 */
#ifdef CONTACT_SETS
static const char *const OPEN_INPUT[] = {"h1", "h3"};
static const double OPEN_VALUE[] = {-0.03, 0.002};
#elif WHEELSET_MOTION
static const char *const OPEN_INPUT[] = {"w_L", "r_R"};
static const double OPEN_VALUE[] = {0.5, 1e-4};
#else
static const char *const OPEN_INPUT[] = {"Q_L", "r_R"};
static const double OPEN_VALUE[] = {-3e5, 1e-4};
#endif
/* inputs away from 0, every one (so that the jump rule and the ramps act) */
static void typical_inputs(ModelInstance *c) {
    int n = 0;
    for (unsigned vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLES[vr].type == TYPE_REAL && VARIABLES[vr].causality == CAUSALITY_INPUT) {
            double v = VARIABLES[vr].start;
            v = v != 0.0 ? v * (1.0 + 0.01 * (n % 3)) : 1e-4 * (1 + n % 3) * (n % 2 ? -1 : 1);
            set_reals(c, &vr, 1, &v);
            n++;
        }
}

/* check_fd in initialization mode, after a step (CS) and in continuous-time mode (ME) */
static void fd_everywhere(int uni, int soi, int open, const char *label) {
    for (int type = 0; type < (has_me() ? 2 : 1); type++) {
        const InterfaceType it = type == 0 ? CoSimulation : ModelExchange;
        const char *tn = type == 0 ? "CS" : "ME";
        char what[200];
        for (int phase = 0; phase < 2; phase++) {
            ModelInstance *c = prepared(it, uni, soi, NULL, NULL, 0, 1);
            typical_inputs(c);
            if (open) for (int i = 0; i < 2; i++) {
                unsigned vr = vr_of(OPEN_INPUT[i]);
                set_reals(c, &vr, 1, &OPEN_VALUE[i]);
            }
            if (phase == 1) {
#if FMI_VERSION == 2
                fmi2ExitInitializationMode(c);
#else
                fmi3ExitInitializationMode(c);
#endif
                if (it == CoSimulation) {
                    do_step(c, 0.0, 1e-3);
                    typical_inputs(c);   /* a jump of every input at this point */
                    if (open) for (int i = 0; i < 2; i++) {
                        unsigned vr = vr_of(OPEN_INPUT[i]);
                        double v = OPEN_VALUE[i] * 1.01;
                        set_reals(c, &vr, 1, &v);
                    }
                } else {
                    to_continuous_time(c);
                }
            }
            snprintf(what, sizeof what, "%s %s, %s", tn, phase == 0 ? "initialization mode" :
                     type == 0 ? "after a step" : "continuous-time mode", label);
            check_fd(c, what);
            free_instance(c);
        }
    }
}


/* ---- model exchange helpers for the cases of issue 33 ---------------------------------------- */
#define NX (N_STATES > 0 ? N_STATES : 1)
#define NZ (N_EVENT_INDICATORS > 0 ? N_EVENT_INDICATORS : 1)

static int me_enter_ct(ModelInstance *c) {
#if FMI_VERSION == 2
    return fmi2EnterContinuousTimeMode(c);
#else
    return fmi3EnterContinuousTimeMode(c);
#endif
}
static int me_enter_event(ModelInstance *c) {
#if FMI_VERSION == 2
    return fmi2EnterEventMode(c);
#else
    return fmi3EnterEventMode(c);
#endif
}
static int me_set_time(ModelInstance *c, double t) {
#if FMI_VERSION == 2
    return fmi2SetTime(c, t);
#else
    return fmi3SetTime(c, t);
#endif
}
static int me_get_states(ModelInstance *c, double *x) {
#if FMI_VERSION == 2
    return fmi2GetContinuousStates(c, x, N_STATES);
#else
    return fmi3GetContinuousStates(c, x, N_STATES);
#endif
}
static int me_set_states(ModelInstance *c, const double *x) {
#if FMI_VERSION == 2
    return fmi2SetContinuousStates(c, x, N_STATES);
#else
    return fmi3SetContinuousStates(c, x, N_STATES);
#endif
}
static int me_get_derivatives(ModelInstance *c, double *dx) {
#if FMI_VERSION == 2
    return fmi2GetDerivatives(c, dx, N_STATES);
#else
    return fmi3GetContinuousStateDerivatives(c, dx, N_STATES);
#endif
}
static int me_get_nominals(ModelInstance *c, double *x) {
#if FMI_VERSION == 2
    return fmi2GetNominalsOfContinuousStates(c, x, N_STATES);
#else
    return fmi3GetNominalsOfContinuousStates(c, x, N_STATES);
#endif
}
static int me_get_indicators(ModelInstance *c, double *z) {
#if FMI_VERSION == 2
    return fmi2GetEventIndicators(c, z, N_EVENT_INDICATORS);
#else
    return fmi3GetEventIndicators(c, z, N_EVENT_INDICATORS);
#endif
}
/* the event-mode update with its outputs, or (null) with a NULL output argument */
static int me_update(ModelInstance *c, int null) {
#if FMI_VERSION == 2
    fmi2EventInfo info;
    return fmi2NewDiscreteStates(c, null ? NULL : &info);
#else
    fmi3Boolean a, b, d, e, g;
    fmi3Float64 t;
    return fmi3UpdateDiscreteStates(c, &a, &b, &d, null ? NULL : &e, &g, &t);
#endif
}
static int me_completed(ModelInstance *c) {
#if FMI_VERSION == 2
    fmi2Boolean a, b;
    return fmi2CompletedIntegratorStep(c, fmi2True, &a, &b);
#else
    fmi3Boolean a, b;
    return fmi3CompletedIntegratorStep(c, fmi3True, &a, &b);
#endif
}
static int set_boolean(ModelInstance *c, unsigned vr, int v) {
#if FMI_VERSION == 2
    fmi2Boolean b = v ? fmi2True : fmi2False;
    return fmi2SetBoolean(c, &vr, 1, &b);
#else
    fmi3Boolean b = v != 0;
    return fmi3SetBoolean(c, &vr, 1, &b, 1);
#endif
}
static void enter_init(ModelInstance *c, int stopDefined, double stop) {
#if FMI_VERSION == 2
    fmi2SetupExperiment(c, fmi2False, 0, 0.0, stopDefined, stop);
    fmi2EnterInitializationMode(c);
#else
    fmi3EnterInitializationMode(c, fmi3False, 0, 0.0, stopDefined, stop);
#endif
}
static int exit_init(ModelInstance *c) {
#if FMI_VERSION == 2
    return fmi2ExitInitializationMode(c);
#else
    return fmi3ExitInitializationMode(c);
#endif
}
static int terminate(ModelInstance *c) {
#if FMI_VERSION == 2
    return fmi2Terminate(c);
#else
    return fmi3Terminate(c);
#endif
}
/* index of the variable vr among the continuous states, or -1 */
static int state_of(unsigned vr) {
    for (int i = 0; i < N_STATES; i++)
        if (STATE_VR[i] == vr) return i;
    return -1;
}
static double max_abs(const double *x, int n) {
    double m = 0.0;
    for (int i = 0; i < n; i++) m = fmax(m, fabs(x[i]));
    return m;
}
/* the Real inputs (at most 8) with values scale * (1, -2, 3, -4, ...) */
static int all_inputs(unsigned *vrs, double *u, double scale) {
    int nu = 0;
    for (unsigned vr = 0; vr < N_VARIABLES && nu < 8; vr++)
        if (VARIABLES[vr].causality == CAUSALITY_INPUT && VARIABLES[vr].type == TYPE_REAL) {
            vrs[nu] = vr;
            u[nu] = scale * (nu + 1) * (nu % 2 ? -1 : 1);
            nu++;
        }
    return nu;
}
/* the serialized state of c (malloc'ed; its size in *size) */
static uint8_t *serialized(ModelInstance *c, size_t *size) {
    void *s = NULL;
    *size = 0;
#if FMI_VERSION == 2
    fmi2GetFMUstate(c, &s);
    fmi2SerializedFMUstateSize(c, s, size);
    uint8_t *b = (uint8_t *)malloc(*size);
    fmi2SerializeFMUstate(c, s, (fmi2Byte *)b, *size);
    fmi2FreeFMUstate(c, &s);
#else
    fmi3GetFMUState(c, &s);
    fmi3SerializedFMUStateSize(c, s, size);
    uint8_t *b = (uint8_t *)malloc(*size);
    fmi3SerializeFMUState(c, s, b, *size);
    fmi3FreeFMUState(c, &s);
#endif
    return b;
}
static int deserialize_into(ModelInstance *c, const uint8_t *b, size_t size) {
    void *t = NULL;
#if FMI_VERSION == 2
    int st = fmi2DeSerializeFMUstate(c, (const fmi2Byte *)b, size, &t);
    if (st <= fmi2Warning) st = fmi2SetFMUstate(c, t);
    if (t) fmi2FreeFMUstate(c, &t);
#else
    int st = fmi3DeserializeFMUState(c, b, size, &t);
    if (st <= fmi3Warning) st = fmi3SetFMUState(c, t);
    if (t) fmi3FreeFMUState(c, &t);
#endif
    return st;
}
/* the instance as a caller sees it (lazy values brought up to date), to compare */
static InstanceState *snapshot(ModelInstance *c) {
    inst_settle(c);
    InstanceState *k = (InstanceState *)malloc(sizeof *k);
    memcpy(k, &c->st, sizeof *k);
    return k;
}
static int unchanged(ModelInstance *c, InstanceState *k) {
    inst_settle(c);
    int same = memcmp(k, &c->st, sizeof *k) == 0;
    free(k);
    return same;
}
static int logged_since(long before) { return log_errors > before; }
static int last_message_has(const char *a, const char *b) {
    return strstr(last_message, a) && (!b || strstr(last_message, b));
}

static int cases(const char *name) {
    const int cs = CoSimulation;
    if (!strcmp(name, "state-counters")) {   /* defect 1 */
#ifdef N_DISCRETISATIONS
        ModelInstance *c = started(cs, 0, 0);
        do_step(c, 0.0, 1e-3);
        tampered_state(c, "nDisc = 70", big_ndisc);
        tampered_state(c, "nDisc = nextDisc = INT_MIN", min_ndisc);
        tampered_state(c, "nextDisc = 9", bad_next);
        free_instance(c);
#else
        printf("SKIP no step-size cache in this model\n");
#endif
    } else if (!strcmp(name, "state-body")) {   /* defect 2 */
        ModelInstance *c = started(cs, 0, 0);
        do_step(c, 0.0, 1e-3);
        tampered_state(c, "a bool field holding 86", bad_bool);
        tampered_state(c, "lifecycle state 12345", bad_lifecycle);
        rng_state = 7;
        tampered_state(c, "a random body", random_body);
        free_instance(c);
    } else if (!strcmp(name, "stop-time")) {   /* defect 3 */
        ModelInstance *c = started(cs, 1, 0.01);
        expect(do_step(c, 0.0, 0.005) == 0, "a step inside stopTime is accepted");
        long logged = log_errors;
        expect(do_step(c, 0.005, 5.0) == 3, "a step past stopTime is refused");
        expect(log_errors > logged, "with the reason logged");
        expect(c->st.time == 0.005, "time unchanged");
        expect(do_step(c, 0.005, 0.005) == 0, "a step up to stopTime is accepted");
        free_instance(c);
        if (has_me()) {
            c = started(ModelExchange, 1, 0.01);
            me_enter_ct(c);   /* SetTime: continuous-time mode only (issue 33 finding 5) */
#if FMI_VERSION == 2
            expect(fmi2SetTime(c, 0.005) == 0, "ME: setTime inside stopTime accepted");
            expect(fmi2SetTime(c, 1.0) == 1, "ME: setTime past stopTime answered Warning");
#else
            expect(fmi3SetTime(c, 0.005) == 0, "ME: setTime inside stopTime accepted");
            expect(fmi3SetTime(c, 1.0) == 1, "ME: setTime past stopTime answered Warning");
#endif
            free_instance(c);
        }
    } else if (!strcmp(name, "init-jacobian")) {   /* defect 4: finite differences of w(h1) */
        for (int type = 0; type < (has_me() ? 2 : 1); type++) {
            ModelInstance *c = instantiate(type == 0 ? CoSimulation : ModelExchange, "case",
                                           INSTANTIATION_TOKEN, 0);
            unsigned soi = vr_of("start_on_inputs"), h1 = vr_of("h1"), w = vr_of("w");
#if FMI_VERSION == 2
            fmi2Boolean on = fmi2True;
            fmi2SetBoolean(c, &soi, 1, &on);
            fmi2EnterInitializationMode(c);
#else
            fmi3Boolean on = fmi3True;
            fmi3SetBoolean(c, &soi, 1, &on, 1);
            fmi3EnterInitializationMode(c, fmi3False, 0, 0.0, fmi3False, 0);
#endif
            double hv = 0.01, dh = 1e-6, wp, wm, seed = 1.0, d;
            hv += dh; set_reals(c, &h1, 1, &hv); get_real(c, w, &wp);
            hv -= 2 * dh; set_reals(c, &h1, 1, &hv); get_real(c, w, &wm);
            hv += dh; set_reals(c, &h1, 1, &hv);
#if FMI_VERSION == 2
            fmi2GetDirectionalDerivative(c, &w, 1, &h1, 1, &seed, &d);
#else
            fmi3GetDirectionalDerivative(c, &w, 1, &h1, 1, &seed, 1, &d, 1);
#endif
            double fd = (wp - wm) / (2 * dh);
            char msg[160];
            snprintf(msg, sizeof msg, "%s init mode, start_on_inputs: dw/dh1 = %.12g, finite "
                     "differences %.12g", type == 0 ? "CS" : "ME", d, fd);
            expect(fabs(d - fd) <= 1e-7 * fmax(1.0, fabs(fd)) && fabs(fd) > 0.01, msg);
            free_instance(c);
        }
    } else if (!strcmp(name, "atomic-set")) {   /* defect 5 */
        ModelInstance *c = started(cs, 0, 0);
        unsigned vrs[2] = {first_of(CAUSALITY_INPUT, TYPE_REAL), first_of(CAUSALITY_OUTPUT, TYPE_REAL)};
        if (vrs[0] == N_VARIABLES) {   /* no inputs (a source): a parameter, fixed by now */
            printf("SKIP no Real inputs\n");
            free_instance(c);
            return 0;
        }
        double v[2] = {0.0123, 1.0};
        InstanceState *keep = (InstanceState *)malloc(sizeof *keep);
        memcpy(keep, &c->st, sizeof *keep);
        expect(set_reals(c, vrs, 2, v) == 3, "setting an input and an output is refused");
        expect(memcmp(keep, &c->st, sizeof *keep) == 0, "and the input is unchanged");
        free(keep);
        free_instance(c);
    } else if (!strcmp(name, "state-table")) {   /* defect 6: calls the standard forbids */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        ModelInstance *c = started(ModelExchange, 0, 0);   /* event mode */
        double x[N_STATES > 0 ? N_STATES : 1] = {0};
#if FMI_VERSION == 2
        expect(fmi2SetContinuousStates(c, x, N_STATES) == 3, "SetContinuousStates in event mode");
        fmi2Real r;
        fmi2Boolean b;
        expect(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &r) == 3, "GetRealStatus on ME");
        expect(fmi2GetBooleanStatus(c, fmi2Terminated, &b) == 3, "GetBooleanStatus on ME");
        fmi2EnterContinuousTimeMode(c);
        expect(fmi2SetInteger(c, NULL, 0, NULL) == 3, "zero-length SetInteger in CT mode");
        expect(fmi2SetBoolean(c, NULL, 0, NULL) == 3, "zero-length SetBoolean in CT mode");
        expect(fmi2SetString(c, NULL, 0, NULL) == 3, "zero-length SetString in CT mode");
        free_instance(c);
        /* FMI 2.0.4 section 3.2.3: blank in instantiated (both are x in initialization mode,
         * which the first version of this case had wrong: issue 33 finding 4) */
        c = instantiate(ModelExchange, "case", INSTANTIATION_TOKEN, 0);
        expect(fmi2GetDerivatives(c, x, N_STATES) == 3, "GetDerivatives in instantiated");
        expect(fmi2GetContinuousStates(c, x, N_STATES) == 3, "GetContinuousStates in instantiated");
#else
        expect(fmi3SetContinuousStates(c, x, N_STATES) == 3, "SetContinuousStates in event mode");
        expect(fmi3EnterEventMode(c) == 3, "EnterEventMode in event mode");
        fmi3EnterContinuousTimeMode(c);
        expect(fmi3SetInt32(c, NULL, 0, NULL, 0) == 3, "zero-length SetInt32 in CT mode");
        expect(fmi3SetBoolean(c, NULL, 0, NULL, 0) == 3, "zero-length SetBoolean in CT mode");
        expect(fmi3SetString(c, NULL, 0, NULL, 0) == 3, "zero-length SetString in CT mode");
#endif
        free_instance(c);
    } else if (!strcmp(name, "instantiate-logged")) {   /* defect 7 */
        long logged = log_errors;
        expect(instantiate(cs, "", INSTANTIATION_TOKEN, 0) == NULL, "empty name: NULL");
        expect(log_errors == logged + 1, "empty name: logged");
        expect(instantiate(cs, NULL, INSTANTIATION_TOKEN, 0) == NULL, "NULL name: NULL");
        expect(log_errors == logged + 2, "NULL name: logged");
#if FMI_VERSION == 2
        expect(instantiate(cs, "x", INSTANTIATION_TOKEN, 3) == NULL, "unknown fmuType: NULL");
        expect(log_errors == logged + 3, "unknown fmuType: logged");
#endif
    } else if (!strcmp(name, "nonfinite-outputs")) {   /* defect 8 */
        ModelInstance *c = started(cs, 0, 0);
        unsigned m = first_of(CAUSALITY_PARAMETER, TYPE_REAL), out = first_of(CAUSALITY_OUTPUT, TYPE_REAL);
        double bad = -1.0, y;
        set_reals(c, &m, 1, &bad);
        expect(get_real(c, out, &y) != 0, "an output with invalid parameters is not read with OK");
        free_instance(c);
        /* inputs beyond double precision: some output overflows (the plate's Phi1 = inf) */
        c = started(cs, 0, 0);
        unsigned in = first_of(CAUSALITY_INPUT, TYPE_REAL);
        if (in < N_VARIABLES) {
            double huge = 1e304;
            set_reals(c, &in, 1, &huge);
            int anyNonFinite = 0, allOk = 1;
            for (unsigned vr = 0; vr < N_VARIABLES; vr++)
                if (VARIABLES[vr].causality == CAUSALITY_OUTPUT && VARIABLES[vr].type == TYPE_REAL) {
                    int st = get_real(c, vr, &y);
                    if (!isfinite(y)) { anyNonFinite = 1; if (st == 0) allOk = 0; }
                }
            expect(anyNonFinite && allOk, "input 1e304: every non-finite output read with a warning");
        }
        free_instance(c);
    } else if (!strcmp(name, "states-freed")) {   /* defect 9: LeakSanitizer judges at exit */
        ModelInstance *c = started(cs, 0, 0);
        void *s1 = NULL, *s2 = NULL;
#if FMI_VERSION == 2
        fmi2GetFMUstate(c, &s1);
        fmi2GetFMUstate(c, &s2);
#else
        fmi3GetFMUState(c, &s1);
        fmi3GetFMUState(c, &s2);
#endif
        free_instance(c);
        expect(1, "two states left to freeInstance");
    } else if (!strcmp(name, "adjoint-null")) {   /* issue 33 finding 1 */
#if FMI_VERSION == 3
        /* an adjoint derivative senses the knowns (nSensitivity = nKnowns), seeds the unknowns:
         * with no unknowns and one known, a NULL sensitivity is a NULL array of one element */
        ModelInstance *c = started(cs, 0, 0);
        unsigned in = first_of(CAUSALITY_INPUT, TYPE_REAL);
        if (in == N_VARIABLES) in = first_of(CAUSALITY_OUTPUT, TYPE_REAL);
        fmi3ValueReference known = in;
        fmi3Float64 seed = 1.0, sens = 7.0;
        long logged = log_errors;
        expect(fmi3GetAdjointDerivative(c, NULL, 0, &known, 1, &seed, 0, NULL, 1) == fmi3Error,
               "adjoint: a NULL sensitivity for one known is refused");
        expect(log_errors > logged, "with the reason logged");
        logged = log_errors;
        expect(fmi3GetAdjointDerivative(c, NULL, 0, &known, 1, NULL, 0, &sens, 1) == fmi3OK
               && sens == 0.0, "adjoint: no unknowns, no seeds: the known's sensitivity is 0");
        expect(fmi3GetDirectionalDerivative(c, NULL, 0, &known, 1, &seed, 1, NULL, 0) == fmi3OK,
               "directional: no unknowns, no sensitivities: OK");
        expect(fmi3GetDirectionalDerivative(c, NULL, 0, &known, 1, NULL, 1, NULL, 0) == fmi3Error
               && log_errors > logged, "directional: a NULL seed for one known is refused");
        free_instance(c);
#else
        printf("SKIP fmi2GetDirectionalDerivative has no adjoint form\n");
#endif
    } else if (!strcmp(name, "newdiscrete-null")) {   /* issue 33 finding 2 */
        /* a NULL output argument of the event update is refused before the update: a support
         * opened by the states below is not switched by the refused call (and is by the next) */
        if (!has_me() || N_EVENT_INDICATORS == 0) { printf("SKIP no event indicators\n"); return 0; }
        ModelInstance *c = started(ModelExchange, 0, 0);
        me_enter_ct(c);
        double x0[NX], x[NX], z[NZ];
        me_get_states(c, x0);
        int opened = 0;   /* a displacement that makes an event indicator negative */
        for (int i = 0; i < N_STATES && !opened; i++)
            for (int sign = -1; sign <= 1 && !opened; sign += 2) {
                memcpy(x, x0, sizeof x);
                x[i] += sign * 0.05;
                me_set_states(c, x);
                me_get_indicators(c, z);
                for (int j = 0; j < N_EVENT_INDICATORS; j++) if (z[j] < 0) opened = 1;
            }
        if (!opened) {   /* the linear model: its indicators are constant */
            printf("SKIP no state makes an event indicator negative (no contact to switch)\n");
            free_instance(c);
            return 0;
        }
        me_enter_event(c);
        InstanceState *keep = snapshot(c);
        long logged = log_errors;
        expect(me_update(c, 1) == 3, "the update with a NULL output argument is refused");
        expect(logged_since(logged) && last_message_has("NULL", NULL), "with the argument named");
        expect(unchanged(c, keep), "and the instance unchanged (no contact switched)");
        keep = snapshot(c);
        expect(me_update(c, 0) == 0, "the update with its arguments is accepted");
        expect(!unchanged(c, keep), "and switches the contact (the refused call would have)");
        free_instance(c);
    } else if (!strcmp(name, "init-mode-calls")) {   /* issue 33 finding 4 */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        /* FMI 2.0.4 section 3.2.3: GetDerivatives and GetNominalsOfContinuousStates are x in
         * initialization mode; FMI 3.0.2 section 2.3.8: GetNominalsOfContinuousStates in
         * terminated. The plate at rest in equilibrium on h (start_on_inputs, dh = 0): every
         * derivative is 0 (closed form), while the state is not */
        ModelInstance *c = instantiate(ModelExchange, "case", INSTANTIATION_TOKEN, 0);
        unsigned in = first_of(CAUSALITY_INPUT, TYPE_REAL);
        set_boolean(c, vr_of("start_on_inputs"), 1);
        enter_init(c, 0, 0);
        double h = 0.004;
        set_reals(c, &in, 1, &h);
        double x[NX], dx[NX], nom[NX], dxe[NX];
        expect(me_get_states(c, x) == 0, "initialization mode: GetContinuousStates OK");
        int st = me_get_derivatives(c, dx);
        expect(st == 0, "initialization mode: the derivatives are given (OK)");
        char msg[200];
        snprintf(msg, sizeof msg, "at rest in equilibrium on h: max |dx| = %.3g with max |x| = "
                 "%.3g", max_abs(dx, N_STATES), max_abs(x, N_STATES));
        expect(st == 0 && max_abs(x, N_STATES) > 1e-4 &&
               max_abs(dx, N_STATES) <= 1e-9 * max_abs(x, N_STATES), msg);
        st = me_get_nominals(c, nom);
        int ones = 1;
        for (int i = 0; i < N_STATES; i++) ones &= nom[i] == 1.0;
        expect(st == 0 && ones, "initialization mode: the nominals are 1.0 (the standard's value "
               "without nominal information)");
        free_instance(c);
        /* riding the ramp h(t0) + dh(t0) t (start_on_ramp): the particular solution s = a + b t
         * of M s'' + C s' + K s = Fh h + Fr dh, so the accelerations are 0 (closed form) while
         * the plate moves */
        c = instantiate(ModelExchange, "case", INSTANTIATION_TOKEN, 0);
        set_boolean(c, vr_of("start_on_inputs"), 1);
        set_boolean(c, vr_of("start_on_ramp"), 1);
        enter_init(c, 0, 0);
        {
            unsigned rv[8];
            double ru[8];
            int nr = all_inputs(rv, ru, 0.002);
            set_reals(c, rv, (size_t)nr, ru);
        }
        st = me_get_derivatives(c, dx);
        me_get_states(c, x);
        double acc = 0.0, rate = 0.0;
        int kin = 1;
        for (int i = 0; i < N_STATES; i++) {
            int j = state_of(DERIVATIVE_VR[i]);
            if (j >= 0) { kin &= dx[i] == x[j]; rate = fmax(rate, fabs(dx[i])); }
            else acc = fmax(acc, fabs(dx[i]));
        }
        snprintf(msg, sizeof msg, "initialization mode on the ramp: max |acceleration| = %.3g, "
                 "max |rate| = %.3g", acc, rate);
        expect(st == 0 && kin && rate > 1e-4 && acc <= 1e-9 * fmax(1.0, rate), msg);
        free_instance(c);
        /* moving: every input set, at rest on 0 (no start_on_inputs): the derivative of a state
         * whose derivative is another state is that state (the modelDescription's derivative
         * relation), and the derivatives equal those right after initialization */
        c = instantiate(ModelExchange, "case", INSTANTIATION_TOKEN, 0);
        enter_init(c, 0, 0);
        unsigned vrs[8];
        double u[8];
        int nu = all_inputs(vrs, u, 0.003);
        set_reals(c, vrs, (size_t)nu, u);
        st = me_get_derivatives(c, dx);
        me_get_states(c, x);
        int any = 0;
        kin = 1;
        for (int i = 0; i < N_STATES; i++) {
            int j = state_of(DERIVATIVE_VR[i]);
            if (j >= 0) kin &= dx[i] == x[j];
            any |= dx[i] != 0.0;
        }
        expect(st == 0 && kin && any, "initialization mode, inputs set: d x_i = x_j where x_j "
               "is the derivative of x_i, and the model is not at rest");
        exit_init(c);
        me_get_derivatives(c, dxe);
        int same = 1;
        for (int i = 0; i < N_STATES; i++)
            same &= fabs(dx[i] - dxe[i]) <= 1e-12 * fmax(1.0, max_abs(dxe, N_STATES));
        expect(same, "the initialization-mode derivatives are those right after it (event mode)");
        me_enter_ct(c);
        terminate(c);
        expect(me_get_nominals(c, nom) == 0, "terminated: GetNominalsOfContinuousStates OK (FMI "
               "2.0.4 section 3.2.3; FMI 3.0.2 section 2.3.8)");
        free_instance(c);
    } else if (!strcmp(name, "set-state-variable")) {   /* issue 33 finding 4 */
        /* FMI 2.0.4 section 3.2.3 condition 5 and FMI 3.0.2 section 3.2.1: a continuous-time
         * state may be set with SetReal / SetFloat64 in continuous-time mode; FMI 3.0.2 section
         * 2.3.5 also in event mode, FMI 2 not (condition 4: inputs and tunable parameters) */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        ModelInstance *c = started(ModelExchange, 0, 0);
        unsigned vr0 = STATE_VR[0];
        double v = 0.0125, x[NX];
        long logged = log_errors;
        int st = set_reals(c, &vr0, 1, &v);
#if FMI_VERSION == 2
        expect(st == 3 && logged_since(logged), "FMI 2 event mode: setting a state is refused");
#else
        me_get_states(c, x);
        expect(st == 0 && x[0] == v, "FMI 3 event mode: a state is set (reinit = false)");
#endif
        me_enter_ct(c);
        v = -0.0075;
        st = set_reals(c, &vr0, 1, &v);
        me_get_states(c, x);
        double y;
        get_real(c, vr0, &y);
        expect(st == 0 && x[0] == v && y == v, "continuous-time mode: the state is set, read "
               "back by GetContinuousStates and GetReal");
        double bad = NAN;
        logged = log_errors;
        InstanceState *keep = snapshot(c);
        expect(set_reals(c, &vr0, 1, &bad) == 3 && logged_since(logged), "a NaN state refused");
        expect(unchanged(c, keep), "and nothing changed");
        free_instance(c);
        c = started(CoSimulation, 0, 0);   /* in co-simulation the variable is an output */
        logged = log_errors;
        expect(set_reals(c, &vr0, 1, &v) == 3 && logged_since(logged), "CS: the output refused");
        free_instance(c);
    } else if (!strcmp(name, "event-mode-settime")) {   /* issue 33 finding 5 */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        /* FMI 2.0.4 section 3.2.3: SetTime in event mode only under condition 8 (pure
         * discrete-time FMUs); FMI 3.0.2 section 2.3.5 does not list it */
        ModelInstance *c = started(ModelExchange, 0, 0);   /* event mode */
        InstanceState *keep = snapshot(c);
        long logged = log_errors;
        expect(me_set_time(c, 0.001) == 3, "SetTime in event mode is refused");
        expect(logged_since(logged), "with the reason logged");
        expect(unchanged(c, keep), "and the instance (its time) unchanged");
        me_enter_ct(c);
        expect(me_set_time(c, 0.001) == 0, "SetTime in continuous-time mode is accepted");
        free_instance(c);
    } else if (!strcmp(name, "number-of-outside")) {   /* issue 33 finding 5 */
#if FMI_VERSION == 3
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        /* FMI 3.0.2: GetNumberOfContinuousStates / EventIndicators are listed in sections
         * 2.3.2 (instantiated) and 2.3.5 (event mode) only */
        ModelInstance *c = instantiate(ModelExchange, "case", INSTANTIATION_TOKEN, 0);
        size_t nx = 99, nz = 99;
        expect(fmi3GetNumberOfContinuousStates(c, &nx) == 0 && nx == N_STATES &&
               fmi3GetNumberOfEventIndicators(c, &nz) == 0 && nz == N_EVENT_INDICATORS,
               "instantiated: both numbers given");
        enter_init(c, 0, 0);
        long logged = log_errors;
        expect(fmi3GetNumberOfContinuousStates(c, &nx) == 3 &&
               fmi3GetNumberOfEventIndicators(c, &nz) == 3 && log_errors >= logged + 2,
               "initialization mode: refused, logged");
        exit_init(c);
        expect(fmi3GetNumberOfContinuousStates(c, &nx) == 0 &&
               fmi3GetNumberOfEventIndicators(c, &nz) == 0, "event mode: given");
        me_enter_ct(c);
        logged = log_errors;
        expect(fmi3GetNumberOfContinuousStates(c, &nx) == 3 &&
               fmi3GetNumberOfEventIndicators(c, &nz) == 3 && log_errors >= logged + 2,
               "continuous-time mode: refused, logged");
        terminate(c);
        logged = log_errors;
        expect(fmi3GetNumberOfContinuousStates(c, &nx) == 3 &&
               fmi3GetNumberOfEventIndicators(c, &nz) == 3 && log_errors >= logged + 2,
               "terminated: refused, logged");
        free_instance(c);
#else
        printf("SKIP FMI 2 has no GetNumberOf functions\n");
#endif
    } else if (!strcmp(name, "me-stop-time")) {   /* issue 33 finding 6 */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        /* FMI 2.0.4 section 2.1.6, FMI 3.0.2 section 2.3.2: computing past stopTime is an Error.
         * The solution advances with CompletedIntegratorStep and EnterEventMode: refused past
         * stopTime. An integrator's trial evaluation past it is answered Warning, never OK */
        ModelInstance *c = started(ModelExchange, 1, 0.01);
        me_enter_ct(c);
        expect(me_set_time(c, 0.005) == 0, "SetTime inside stopTime: OK");
        expect(me_completed(c) == 0, "CompletedIntegratorStep inside stopTime: OK");
        expect(me_set_time(c, 0.0125) == 1, "SetTime past stopTime: Warning");
        double y, dx[NX], x[NX];
        unsigned out = first_of(CAUSALITY_OUTPUT, TYPE_REAL);
        expect(get_real(c, out, &y) == 1, "GetReal past stopTime: Warning, not OK");
        expect(me_get_derivatives(c, dx) == 1, "GetDerivatives past stopTime: Warning, not OK");
        expect(me_get_states(c, x) == 0, "GetContinuousStates (the host's own states): OK");
        InstanceState *keep = snapshot(c);
        long logged = log_errors;
        expect(me_completed(c) == 3 && logged_since(logged) && last_message_has("stopTime", NULL),
               "CompletedIntegratorStep past stopTime: Error, logged");
        logged = log_errors;
        expect(me_enter_event(c) == 3 && logged_since(logged), "EnterEventMode past stopTime: "
               "Error, logged");
        expect(unchanged(c, keep), "both leave the instance unchanged (continuous-time mode)");
        expect(me_set_time(c, 0.01) == 0 && get_real(c, out, &y) == 0 && me_completed(c) == 0 &&
               me_enter_event(c) == 0, "back at stopTime: all OK");
        free_instance(c);
        c = started(ModelExchange, 0, 0);   /* no stopTime: nothing to be past */
        me_enter_ct(c);
        expect(me_set_time(c, 5.0) == 0 && get_real(c, out, &y) == 0 && me_completed(c) == 0,
               "stopTime undefined: any time OK");
        free_instance(c);
    } else if (!strcmp(name, "state-header")) {   /* issue 33 finding 10 */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        /* a co-simulation state (terminated: a lifecycle state an ME instance also has) */
        ModelInstance *cs_ = started(cs, 0, 0);
        do_step(cs_, 0.0, 1e-3);
        terminate(cs_);
        size_t size;
        uint8_t *b = serialized(cs_, &size);
        ModelInstance *me = started(ModelExchange, 0, 0);
        InstanceState *keep = snapshot(me);
        long logged = log_errors;
        expect(deserialize_into(me, b, size) == 3 && logged_since(logged) &&
               last_message_has("co-simulation", "model-exchange"),
               "a CS state into an ME instance: refused, naming both types");
        FMUStateHeader hd;
        memcpy(&hd, b, sizeof hd);
        hd.type = ModelExchange;   /* the header's type flipped in transit */
        memcpy(b, &hd, sizeof hd);
        logged = log_errors;
        expect(deserialize_into(me, b, size) == 3 && logged_since(logged),
               "the CS state with its header's type flipped to ME: refused, logged");
        expect(unchanged(me, keep), "the ME instance unchanged");
        free(b);
        b = serialized(me, &size);   /* and the other way round */
        keep = snapshot(cs_);
        logged = log_errors;
        expect(deserialize_into(cs_, b, size) == 3 && logged_since(logged) &&
               last_message_has("model-exchange", "co-simulation"),
               "an ME state into a CS instance: refused, naming both types");
        expect(unchanged(cs_, keep), "the CS instance unchanged");
        expect(deserialize_into(me, b, size) == 0, "an intact ME state into ME: accepted");
        free(b);
        free_instance(me);
        free_instance(cs_);
    } else if (!strcmp(name, "nonfinite-indicators")) {   /* issue 33 finding 11 */
        if (!has_me()) { printf("SKIP no model exchange\n"); return 0; }
        /* states beyond what double precision holds (finite, accepted): a non-finite event
         * indicator is read with Warning, as every other computed value */
        ModelInstance *c = started(ModelExchange, 0, 0);
        me_enter_ct(c);
        double x[NX], z[NZ];
        char msg[200];
        for (int i = 0; i < N_STATES; i++) x[i] = (i % 2 ? -1.7 : 1.7) * 1e308;
        me_set_states(c, x);
        int st = me_get_indicators(c, z), nonfinite = 0;
        for (int j = 0; j < N_EVENT_INDICATORS; j++) nonfinite |= !isfinite(z[j]);
        snprintf(msg, sizeof msg, "states +-1.7e308: event indicators non-finite (%d) read with "
                 "Warning, finite ones with OK (status %d)", nonfinite, st);
        expect(nonfinite ? st == 1 : st == 0, msg);
        free_instance(c);
        /* initialization mode computes the continuous states: inputs beyond double precision
         * give non-finite ones (at rest in equilibrium on them, where the model has that) */
        c = instantiate(ModelExchange, "case", INSTANTIATION_TOKEN, 0);
        for (unsigned vr = 0; vr < N_VARIABLES; vr++)
            if (!strcmp(VARIABLES[vr].name, "start_on_inputs")) set_boolean(c, vr, 1);
        enter_init(c, 0, 0);
        unsigned vrs[8];
        double u[8];
        int nu = all_inputs(vrs, u, 1.7e308 / 8);
        set_reals(c, vrs, (size_t)nu, u);
        st = me_get_states(c, x);
        nonfinite = 0;
        for (int i = 0; i < N_STATES; i++) nonfinite |= !isfinite(x[i]);
        snprintf(msg, sizeof msg, "initialization mode, inputs ~1e308: states non-finite (%d) "
                 "read with Warning, finite ones with OK (status %d)", nonfinite, st);
        expect(nonfinite ? st == 1 : st == 0, msg);
        st = me_get_indicators(c, z);
        nonfinite = 0;
        for (int j = 0; j < N_EVENT_INDICATORS; j++) nonfinite |= !isfinite(z[j]);
        snprintf(msg, sizeof msg, "initialization mode: event indicators non-finite (%d) read "
                 "with Warning, finite ones with OK (status %d)", nonfinite, st);
        expect(nonfinite ? st == 1 : st == 0, msg);
        free_instance(c);
    } else if (!strcmp(name, "long-step")) {   /* issue 33 finding 3 */
        /* one step of 1e4 s and one of 1e5 s with unilateral contacts finish within 1 s (the
         * watchdog fails the case otherwise) and give the state of the same interval split in
         * steps: 1 s of 1 ms steps (every event of the start), then ten equal steps */
        if (!has_var("unilateral")) { printf("SKIP no unilateral contacts\n"); return 0; }
        const double limit = 1.0, lengths[2] = {1e4, 1e5};
        for (int k = 0; k < 2; k++) {
            const double L = lengths[k];
            ModelInstance *one = prepared(cs, 1, 0, LONG_INPUTS, LONG_VALUES, N_LONG, 0);
            watchdog(limit * 5);
            double t0 = now();
            int st = do_step(one, 0.0, L);
            double took = now() - t0;
            watchdog(0);
            char msg[300];
            snprintf(msg, sizeof msg, "one step of %g s: status %d in %.3f s (limit %g s)", L, st,
                     took, limit);
            expect(st == 0 && took < limit, msg);
            ModelInstance *split = prepared(cs, 1, 0, LONG_INPUTS, LONG_VALUES, N_LONG, 0);
            double t = 0.0;
            int ok = 1;
            watchdog(limit * 20);
            for (int i = 0; i < 1000; i++, t = 1e-3 * i) {
                ramp_to(split, t);
                ok &= do_step(split, t, 1e-3) == 0;
            }
            t = 1.0;
            for (int i = 0; i < 10; i++) {
                double h = (L - 1.0) / 10;
                ramp_to(split, t);
                ok &= do_step(split, t, h) == 0;
                t += h;
            }
            watchdog(0);
            ramp_to(one, L);   /* the outputs at L on the inputs there */
            ramp_to(split, L);
            char worst[300];
            int agree = outputs_agree(one, split, worst, sizeof worst);
            snprintf(msg, sizeof msg, "one step of %g s = the same interval split in 1010 steps "
                     "(%s)", L, worst);
            expect(ok && agree, msg);
            free_instance(one);
            free_instance(split);
        }
    } else if (!strcmp(name, "long-step-ramp")) {   /* issue 33 finding 3, the contract fuzzer's */
        /* one step of 1e6 s (the longest a host may ask) under inputs ramped without end (h1, h3
         * rise by 1.2 km and 8.4 km, h4 dropped 8.5 mm), after a 3 ms step on the drop: supports
         * lift off one after another, the plate is left on sets whose closed supports do not
         * hold it, where no bound proves a stretch free of events and the scan samples. Within 2 s
         * of CPU time (the watchdog's wall limit is for a hang), with OK or a refusal (Discard
         * or Error); it took 7.6 s when each sample interval computed its own exponential */
#ifndef CONTACT_SETS
        printf("SKIP the plate's supports only\n");
        return 0;
#else
        if (!has_var("unilateral")) { printf("SKIP no unilateral contacts\n"); return 0; }
        static const char *const names[] = {"h4", "dh1", "dh3"};
        static const double values[] = {-0.0084838621508375889, 0.0011720852911616796,
                                        0.0084040024339798909};
        const double limit = 2.0, t0 = 0.0031917583663107372, L = 1e6 - t0;
        ModelInstance *one = prepared(cs, 1, 0, names, values, 1, 0);
        int st0 = do_step(one, 0.0, t0);
        for (int i = 1; i < 3; i++) {   /* then the ramps */
            unsigned vr = vr_of(names[i]);
            set_reals(one, &vr, 1, &values[i]);
        }
        watchdog(60);
        clock_t c0 = clock();
        int st = do_step(one, t0, L);
        double took = (double)(clock() - c0) / CLOCKS_PER_SEC;
        watchdog(0);
        char msg[300];
        snprintf(msg, sizeof msg, "one step of %g s on ramped inputs: status %d in %.3f s of CPU "
                 "time (limit %g s)", L, st, took, limit);
        expect(st0 == 0 && took < limit && (st == 0 || st == 2 || st == 3), msg);
        free_instance(one);
#endif
    } else if (!strcmp(name, "zeno-step-cost")) {   /* issue 33 finding 3, the Zeno rule's step */
        /* an undamped plate (wheelset, with its axle-box springs where it carries them) dropped
         * 2 cm onto its supports bounces without end; one step of 1e5 s holds far more than the
         * 1000 events the Zeno rule allows, each found by a Brent search on the exact solution.
         * With h1 ramped (1 mm/s) the plate's step took 2.8-3.1 s of CPU time under ASan (73,000
         * exponentials) before its Error; now (shared states, spared searches, the work budget)
         * it is refused within the contract fuzzer's per-call limit (2 s of CPU time), with
         * Error, the reason naming the Zeno rule, and the instance unchanged */
        if (!has_var("unilateral")) { printf("SKIP no unilateral contacts\n"); return 0; }
#ifdef CONTACT_SETS
        static const char *const names[] = {"b1", "b2", "b3", "b4", "h1", "h2", "h3", "h4"};
        static const double values[] = {0, 0, 0, 0, -0.02, -0.02, -0.02, -0.02};
        static const char *const ramp = "dh1", *const out = "w";
#else
        static const char *const names[] = {"b_c", "r_L", "r_R"};
        static const double values[] = {0, -0.02, -0.02};
        static const char *const ramp = "dr_L", *const out = "z";
#endif
        const double limit = 2.0, L = 1e5, rate = 1e-3;
        const char *nm[12];
        double vl[12];
        int n = 0;
        for (; n < (int)(sizeof values / sizeof values[0]); n++) { nm[n] = names[n]; vl[n] = values[n]; }
        if (has_var("b_L")) {   /* the motion-coupled wheelset: its axle-box dampers off too */
            nm[n] = "b_L"; vl[n++] = 0.0;
            nm[n] = "b_R"; vl[n++] = 0.0;
        }
        for (int k = 0; k < 2; k++) {   /* inputs held, then one ramped */
            ModelInstance *one = prepared(cs, 1, 0, nm, vl, n, 0);
            if (k == 1) {
                unsigned vr = vr_of(ramp);
                set_reals(one, &vr, 1, &rate);
            }
            double w0 = NAN, w1 = NAN;
            get_real(one, vr_of(out), &w0);
            watchdog(60);
            long logged = log_errors;
            clock_t c0 = clock();
            int st = do_step(one, 0.0, L);
            double took = (double)(clock() - c0) / CLOCKS_PER_SEC;
            watchdog(0);
            char msg[1600];
            snprintf(msg, sizeof msg, "one step of %g s (%s): status %d in %.3f s of CPU time "
                     "(limit %g s), logged: %s", L, k ? ramp : "inputs held", st, took, limit,
                     last_message);
            expect(st == 3 && took < limit && log_errors > logged &&
                   strstr(last_message, "Zeno rule") && strstr(last_message, "chattering"), msg);
            get_real(one, vr_of(out), &w1);
            expect(one->st.time == 0.0 && w1 == w0, "the refused step left the time and the "
                   "outputs as they were");
            free_instance(one);
        }
    } else if (!strcmp(name, "zeno-squarings-cost")) {   /* the campaign's slow step (issue 33) */
        /* the contract fuzzer's draw of sequence 2104 (seed 4, wheelset_unilateral FMI 3): a
         * half gauge e0 = 1e20 m, so the roll stiffness k_c e0^2 / J_ws is near 1e46 s^-2 and
         * every exponential of the event scan squares about 140 times (la_expm); rails with a
         * quadratic term (issue 27's ddr), so the scan samples. A budget counting exponentials
         * alike let such a step of 0.92 ms run 2.3 s of CPU time under ASan (16,000 exponentials,
         * 530,000 squarings) and answer OK; weighed by their squarings the step is refused
         * within the contract fuzzer's 2 s, or answered, but no longer slowly */
        if (!has_var("unilateral") || !has_var("e0") || !has_var("ddr_L")) {
            printf("SKIP no unilateral wheelset with ddr inputs\n");
            return 0;
        }
        static const char *const nm[] = {"e0", "y_L", "y_R"};
        static const double vl[] = {1e20, 1.0, 1.0};
        static const char *const in[] = {"r_L", "r_R", "dr_L", "dr_R", "ddr_L", "ddr_R"};
        static const double iv[] = {8.5618472358555135e-4, 1.7925703049027384e-10, 0.0,
                                    1.3268957665502098e-06, -0.0053448575449322449,
                                    0.0049109716100769578};
        const double limit = 2.0, L = 9.1970326999532711e-4;
        ModelInstance *one = prepared(cs, 1, 0, nm, vl, 3, 0);
        for (int i = 0; i < 6; i++) {
            unsigned vr = vr_of(in[i]);
            set_reals(one, &vr, 1, &iv[i]);
        }
        watchdog(60);
        long logged = log_errors;
        clock_t c0 = clock();
        int st = do_step(one, 0.0, L);
        double took = (double)(clock() - c0) / CLOCKS_PER_SEC;
        watchdog(0);
        char msg[1600];
        snprintf(msg, sizeof msg, "one step of %g s with e0 = 1e20 m: status %d in %.3f s of CPU "
                 "time (limit %g s), logged: %s", L, st, took, limit, st ? last_message : "");
        expect(took < limit && (st == 0 || (st == 3 && log_errors > logged &&
                                            strstr(last_message, "Zeno rule") &&
                                            strstr(last_message, "work budget"))), msg);
        free_instance(one);
    } else if (!strcmp(name, "grazing-landing")) {   /* issue 33: split n_liftoff_L 8 / 9 */
        /* A wheel in flight with N_L inside the Zeno gate on the contact side (0 < N_L < tol,
         * as a wheel just lifted off is, by its event's rounding), moving away (its rail drops
         * faster than it falls), then landing: both wheels open, so the whole rest of the step
         * is one sample interval. The landing counts from the zero after N_L's minimum, not from
         * the step's start (the scan put it at the start: a landing and a lift-off again at
         * once, one more lift-off than two half steps counted). References: the same interval
         * in 1000 steps (each short interval samples the minimum) and the landing's time from
         * the flight time t_flight_L. */
        if (!has_var("unilateral") || !has_var("r_L") || !has_var("t_flight_L")) {
            printf("SKIP no wheel-rail contacts\n");
            return 0;
        }
        const unsigned rl = vr_of("r_L"), rr = vr_of("r_R"), drl = vr_of("dr_L"),
                       nl = vr_of("N_L"), tf = vr_of("t_flight_L"), nlo = vr_of("n_liftoff_L"),
                       n0l = vr_of("N0_L"), n0r = vr_of("N0_R");
        const double T = 0.02, t1 = 1e-3, down = -0.01, rate = -0.5;
        ModelInstance *c[2];
        double flight[2], lifts[2];
        for (int path = 0; path < 2; path++) {   /* one step, then the same in 1000 steps */
            c[path] = prepared(cs, 1, 0, NULL, NULL, 0, 0);
            ModelInstance *m = c[path];
            double v = down, n0[2], N = 0;
            set_reals(m, &rl, 1, &v);   /* both rails 1 cm down: the wheelset falls */
            set_reals(m, &rr, 1, &v);
            do_step(m, 0.0, t1);
            get_real(m, n0l, &n0[0]);
            get_real(m, n0r, &n0[1]);
            const double tol = 1e-9 * fmax(fabs(n0[0]), fabs(n0[1]));
            set_reals(m, &drl, 1, &rate);   /* the left rail drops faster than the wheel */
            /* N_L is affine in r_L (the rail's spring and its damper's impulse): a secant */
            double r = down, r2 = down + 1e-6, N2 = 0;
            get_real(m, nl, &N);
            set_reals(m, &rl, 1, &r2);
            get_real(m, nl, &N2);
            r = down + (0.5 * tol - N) * (r2 - down) / (N2 - N);   /* N_L at half the gate */
            set_reals(m, &rl, 1, &r);
            get_real(m, nl, &N);
            if (path == 0) {
                char msg[300];
                snprintf(msg, sizeof msg, "set up: N_L = %.3g N inside the gate (0, %.3g) at t1",
                         N, tol);
                expect(N > 0 && N < tol, msg);
                do_step(m, t1, T);
            } else {
                for (int i = 0; i < 1000; i++) {
                    const double t = t1 + i * (T / 1000), x = r + rate * (t - t1);
                    if (i) set_reals(m, &rl, 1, &x);
                    do_step(m, t, T / 1000);
                }
            }
            const double x = r + rate * T;
            set_reals(m, &rl, 1, &x);
            get_real(m, tf, &flight[path]);
            get_real(m, nlo, &lifts[path]);
        }
        char msg[400];
        snprintf(msg, sizeof msg, "one step of %g s: n_liftoff_L %g, t_flight_L %.12g s; in 1000 "
                 "steps %g, %.12g s", T, lifts[0], flight[0], lifts[1], flight[1]);
        expect(lifts[0] == lifts[1] && fabs(flight[0] - flight[1]) < 1e-9, msg);
        snprintf(msg, sizeof msg, "the wheel flew on after t1 (t_flight_L %.12g s > t1 %g s)",
                 flight[0], t1);
        expect(flight[0] > t1 + 1e-6, msg);
        free_instance(c[0]);
        free_instance(c[1]);
    } else if (!strcmp(name, "derivatives-all-unknowns")) {   /* issue 33 finding 7 */
        fd_everywhere(has_var("unilateral") && VARIABLES[vr_of("unilateral")].start != 0.0, 0, 0,
                      "every unknown, every known");
    } else if (!strcmp(name, "wheelset-init-derivatives")) {   /* issue 33 finding 8 */
        fd_everywhere(has_var("unilateral") && VARIABLES[vr_of("unilateral")].start != 0.0, 1, 0,
                      "start_on_inputs");
    } else if (!strcmp(name, "unilateral-derivatives")) {   /* issue 33 finding 9 */
        if (!has_var("unilateral")) { printf("SKIP no unilateral contacts\n"); return 0; }
        fd_everywhere(1, 0, 1, "unilateral, one support open");
        fd_everywhere(1, 1, 1, "unilateral, start_on_inputs, one support open at t0");
    } else if (!strcmp(name, "wheelset-open-contact-derivatives")) {   /* issue 33 finding 9 */
        /* a wheel opened (or closed) by its rail since the contact set was last decided: in
         * initialization mode, at t0 before any step, and landed again after a step in flight;
         * every output against finite differences (their open side: F_w and its followers 0) */
        if (!has_var("unilateral") || !has_var("r_L")) { printf("SKIP no wheel-rail contacts\n"); return 0; }
        const unsigned rl = vr_of("r_L");
        const double drop = -0.01, back = 0.0;   /* the left rail 1 cm down, then back */
        for (int type = 0; type < (has_me() ? 2 : 1); type++) {
            const InterfaceType it = type == 0 ? CoSimulation : ModelExchange;
            for (int phase = 0; phase < 3; phase++) {
                ModelInstance *c = prepared(it, 1, 0, NULL, NULL, 0, phase == 0);
                if (phase == 1 && it == ModelExchange) to_continuous_time(c);   /* states known */
                typical_inputs(c);
                set_reals(c, &rl, 1, &drop);
                if (phase == 2) {   /* in flight after a step, then the rail back up */
                    if (it == CoSimulation) do_step(c, 0.0, 1e-3);
                    else to_continuous_time(c);
                    set_reals(c, &rl, 1, &back);
                }
                char what[200];
                snprintf(what, sizeof what, "%s %s", type == 0 ? "CS" : "ME",
                         phase == 0 ? "initialization mode, r_L 1 cm down" :
                         phase == 1 ? "r_L 1 cm down at t0" : "r_L 1 cm down, a step, r_L back");
#if !WHEELSET_MOTION
                if (it == CoSimulation) {   /* the situation meant: the outputs' set switched */
                    const int on = get_bool(c, vr_of("contact_L"));
                    char why[240];
                    snprintf(why, sizeof why, "%s: contact_L %d (%s)", what, on,
                             phase < 2 ? "lifted off by the rail" : "landed by the rail");
                    expect(on == (phase == 2), why);
                }
#endif
                check_fd(c, what);
                free_instance(c);
            }
        }
    } else if (!strcmp(name, "derivatives-one-computation")) {   /* issue 33 finding 12 */
        if (!has_me() || !has_var("unilateral")) { printf("SKIP no model exchange contacts\n"); return 0; }
        for (int open = 0; open < 2; open++) {
            ModelInstance *c = prepared(ModelExchange, 1, 0, open ? OPEN_INPUT : NULL,
                                        OPEN_VALUE, open ? 2 : 0, 0);
            to_continuous_time(c);
            int same = 1, tries = 0;
            double x[N_STATES], dx[N_STATES];
            get_states(c, x);
            for (int r = 0; r < 50; r++, tries++) {   /* states around the start */
                double xr[N_STATES];
                for (int k = 0; k < N_STATES; k++) xr[k] = x[k] + 1e-3 * (uniform() - 0.5) * (1 + fabs(x[k]));
                set_states(c, xr);
#if FMI_VERSION == 2
                fmi2GetDerivatives(c, dx, N_STATES);
#else
                fmi3GetContinuousStateDerivatives(c, dx, N_STATES);
#endif
                for (int k = 0; k < N_STATES; k++) {
                    double y;
                    get_real(c, DERIVATIVE_VR[k], &y);
                    if (memcmp(&y, &dx[k], sizeof y)) {
                        if (same) printf("  %s: GetDerivatives %.17g, GetReal %.17g\n",
                                         VARIABLES[DERIVATIVE_VR[k]].name, dx[k], y);
                        same = 0;
                    }
                }
            }
            char msg[200];
            snprintf(msg, sizeof msg, "ME unilateral%s: GetDerivatives = GetReal of the "
                     "derivatives bit for bit at %d states", open ? ", one support open" : "", tries);
            expect(same, msg);
            free_instance(c);
        }
    } else if (!strcmp(name, "parameter-derivatives")) {
        /* Initialization Mode counts the parameters among the knowns (FMI 2.0.4 section 2.1.9,
         * FMI 3.0.2 section 2.2.11); the oracle is statics: the four static loads sum to m g,
         * so sum_j dQ0_j/dm = g and sum_j dQ0_j/dg = m, and the default plate is symmetric, so
         * each dQ0_j/dm = g / 4 */
        unsigned q0[4] = {vr_of("Q0_1"), vr_of("Q0_2"), vr_of("Q0_3"), vr_of("Q0_4")};
        unsigned m = vr_of("m"), g = vr_of("g");
        ModelInstance *c = instantiate(cs, "case", INSTANTIATION_TOKEN, 0);
#if FMI_VERSION == 2
        fmi2SetupExperiment(c, fmi2False, 0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
#else
        fmi3EnterInitializationMode(c, fmi3False, 0, 0.0, fmi3False, 0.0);
#endif
        double mv, gv, before[4], after[4];
        get_real(c, m, &mv);
        get_real(c, g, &gv);
        for (int j = 0; j < 4; j++) get_real(c, q0[j], &before[j]);
        double dm[4], dg[4], one = 1.0;
        int st = 0;
        for (int j = 0; j < 4; j++) {
#if FMI_VERSION == 2
            st |= fmi2GetDirectionalDerivative(c, &q0[j], 1, &m, 1, &one, &dm[j]);
            st |= fmi2GetDirectionalDerivative(c, &q0[j], 1, &g, 1, &one, &dg[j]);
#else
            st |= fmi3GetDirectionalDerivative(c, &q0[j], 1, &m, 1, &one, 1, &dm[j], 1);
            st |= fmi3GetDirectionalDerivative(c, &q0[j], 1, &g, 1, &one, 1, &dg[j], 1);
#endif
        }
        expect(st == 0, "Initialization Mode: dQ0_j/dm and dQ0_j/dg answered OK");
        double sm = dm[0] + dm[1] + dm[2] + dm[3], sg = dg[0] + dg[1] + dg[2] + dg[3];
        char msg[200];
        snprintf(msg, sizeof msg, "sum dQ0_j/dm = %.12g, g = %.12g", sm, gv);
        expect(fabs(sm - gv) <= 1e-7 * gv, msg);
        snprintf(msg, sizeof msg, "sum dQ0_j/dg = %.12g, m = %.12g", sg, mv);
        expect(fabs(sg - mv) <= 1e-7 * mv, msg);
        int each = 1;
        for (int j = 0; j < 4; j++) each &= fabs(dm[j] - gv / 4) <= 1e-7 * gv;
        expect(each, "symmetric plate: each dQ0_j/dm = g / 4");
        for (int j = 0; j < 4; j++) get_real(c, q0[j], &after[j]);
        expect(!memcmp(before, after, sizeof before), "the instance's values unchanged, bit for bit");
        free_instance(c);
    } else {
        fprintf(stderr, "unknown case %s\n", name);
        return 2;
    }
    return failures ? 3 : 0;
}

int main(int argc, char **argv) {
    setvbuf(stdout, NULL, _IOLBF, 0);
#ifdef STATE_TOKEN_LEN
    if (argc == 4 && !strcmp(argv[1], "fuzz"))
        return fuzz(strtoull(argv[2], NULL, 10), strtol(argv[3], NULL, 10));
#endif
    if (argc == 3 && !strcmp(argv[1], "case")) return cases(argv[2]);
    fprintf(stderr, "usage: %s fuzz SEED N | case NAME\n", argv[0]);
    return 2;
}
