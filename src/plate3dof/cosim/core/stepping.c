/* The stepping core of plate3dof's co-simulation master (plate3dof.cosim.core).
 *
 * The Python master (plate3dof.cosim.master.Cosimulation) plans a run: which FMI calls, in
 * which order, with which value references and buffers, for every communication step of
 * its scheme. plate3dof.cosim.core writes that plan down once per run as a table of
 * operations (op_t) over one array of double registers, and this file executes the steps:
 * the same FMI calls in the same order with the same arguments, and the scheme's arithmetic
 * written as the Python master writes it (IEEE double, no contraction: -ffp-contract=off),
 * so that the results are bit-identical. Python keeps the set-up, the initialization, the
 * results and the error messages: on the first failed call the core stops and reports
 * where (the operation, the step, the status, the FMU's message count before the call).
 *
 * No FMI header is included: the few types an FMI 2 call needs are spelled out below (the
 * standard's fmi2TypesPlatform.h: fmi2Status is an int enum, fmi2ValueReference unsigned
 * int, fmi2Boolean int), so the core builds from its one source file. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#if defined(_WIN32)
#define P3_EXPORT __declspec(dllexport)
#else
#define P3_EXPORT __attribute__((visibility("default")))
#endif

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int (*get_real_t)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef int (*get_int_t)(fmi2Component, const fmi2ValueReference *, size_t, int *);
typedef int (*set_real_t)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
typedef int (*set_int_t)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
typedef int (*do_step_t)(fmi2Component, double, double, int);
typedef int (*get_state_t)(fmi2Component, void **);
typedef int (*set_state_t)(fmi2Component, void *);

/* operation codes; the Python side (core/__init__.py, OPS) has the same numbers */
enum {
    OP_GET_REAL = 1, OP_GET_INT = 2,                  /* Integer and Boolean: fmi2Integer buffers */
    OP_SET_REAL = 3, OP_SET_INT = 4, OP_SET_BOOL = 5,
    OP_DO_STEP = 6,
    OP_GET_STATE = 7, OP_SET_STATE = 8, OP_FREE_STATE = 9,
    OP_COPY = 10,       /* reg[a[j]] = reg[b[j]] */
    OP_RAMP = 11,       /* reg[a[j]] = (reg[b[j]] - reg[c[j]]) / dt: Gauss-Seidel's secant rate */
    OP_FEED = 12,       /* reg[a[j]] = feed[(k + row) * n + j]: inputs fed from arrays */
    OP_RECORD = 13      /* rows[(k + 1) * ncols + a[j]] = reg[b[j]] */
};

/* one operation; every field an int64 so that Python fills the table as one numpy array */
typedef struct {
    int64_t code, inst, when, n;
    int64_t fn;          /* the FMI function (taken from the FMU binary fmpy loaded) */
    int64_t vr;          /* fmi2ValueReference[n] */
    int64_t buf;         /* the call's value buffer (double[n] or int[n]), the state slot, the feed */
    int64_t a, b, c;     /* int64 register (or column) indices, see the codes */
    int64_t warn_stop;   /* a Warning status stops the run (the master's allow_warnings) */
    int64_t row;         /* OP_FEED: the row offset from k (0: t_k, 1: t_k+1) */
} op_t;

/* the run's description: hdr (int64) and its pointers */
enum {
    H_SCHEME, H_NSTEPS, H_NCOLS, H_NINST,
    H_MAX_ITER, H_NCONN, H_NGROUPS, H_NPAIRS,
    H_U0, H_Y, H_YN, H_U, H_CHANGE, H_BOUND, H_SCALE,   /* register offsets (iterative) */
    H_LOOPED, H_GROUP, H_PAIRS,                          /* pointers: int64 arrays */
    H_LEN
};
enum { SCHEME_FIXED = 0, SCHEME_ITERATIVE = 1 };
/* the phases (op table ranges): fixed-step schemes run PRE, STEP, POST, RECORD; the iterative
 * scheme VALUES, SAVE, PASS and, per further pass, RESTORE, SETU, PASS; then FREE, RECORD */
enum { PH_PRE, PH_STEP, PH_POST, PH_RECORD, PH_VALUES, PH_SAVE, PH_RESTORE, PH_SETU, PH_PASS,
       PH_FREE, PH_N };
/* results */
enum { RUN_OK = 0, RUN_CALL_FAILED = 1, RUN_NO_CONVERGENCE = 2 };
/* err[]: what the Python side needs to raise the master's own error */
enum { E_OP, E_STATUS, E_START, E_STEP, E_PASSES, E_LEN };

#define WARNING 1

typedef struct {
    const op_t *ops;
    const int64_t *phase;        /* PH_N + 1 offsets into ops */
    double *reg;
    double *rows;
    int64_t ncols;
    int64_t *const *counts;      /* per instance: {messages logged, errors logged} */
    const int64_t *comp;         /* per instance: the fmi2Component */
    int64_t *err;
} run_t;

/* One FMI call's outcome, checked as the Python master checks it: a status above Warning, a
 * Warning where it is not allowed, or an error the FMU logged during the call (a status OK
 * with a logged error) stops the run. */
static int checked(const run_t *r, int64_t i, int64_t k, int status, int64_t msgs0, int64_t errs0)
{
    const op_t *op = &r->ops[i];
    if (status > WARNING || (status == WARNING && op->warn_stop) || r->counts[op->inst][1] != errs0) {
        r->err[E_OP] = i;
        r->err[E_STATUS] = status;
        r->err[E_START] = msgs0;
        r->err[E_STEP] = k;
        return 1;
    }
    return 0;
}

static int exec_phase(const run_t *r, int ph, int64_t k, double t, double dt)
{
    for (int64_t i = r->phase[ph]; i < r->phase[ph + 1]; i++) {
        const op_t *op = &r->ops[i];
        const int64_t n = op->n;
        const int64_t *a = (const int64_t *)(intptr_t)op->a;
        const int64_t *b = (const int64_t *)(intptr_t)op->b;
        const int64_t *c = (const int64_t *)(intptr_t)op->c;
        double *reg = r->reg;
        if (op->code >= OP_COPY) {   /* no FMI call */
            switch (op->code) {
            case OP_COPY:
                for (int64_t j = 0; j < n; j++) reg[a[j]] = reg[b[j]];
                break;
            case OP_RAMP:
                for (int64_t j = 0; j < n; j++) reg[a[j]] = (reg[b[j]] - reg[c[j]]) / dt;
                break;
            case OP_FEED: {
                const double *feed = (const double *)(intptr_t)op->buf + (k + op->row) * n;
                for (int64_t j = 0; j < n; j++) reg[a[j]] = feed[j];
                break;
            }
            case OP_RECORD: {
                double *row = r->rows + (k + 1) * r->ncols;
                for (int64_t j = 0; j < n; j++) row[a[j]] = reg[b[j]];
                break;
            }
            default:
                break;
            }
            continue;
        }
        fmi2Component comp = (fmi2Component)(intptr_t)r->comp[op->inst];
        const fmi2ValueReference *vr = (const fmi2ValueReference *)(intptr_t)op->vr;
        const int64_t msgs0 = r->counts[op->inst][0], errs0 = r->counts[op->inst][1];
        int status = 0;
        switch (op->code) {
        case OP_GET_REAL: {
            double *buf = (double *)(intptr_t)op->buf;
            status = ((get_real_t)(intptr_t)op->fn)(comp, vr, (size_t)n, buf);
            if (status <= WARNING)
                for (int64_t j = 0; j < n; j++) reg[a[j]] = buf[j];
            break;
        }
        case OP_GET_INT: {
            int *buf = (int *)(intptr_t)op->buf;
            status = ((get_int_t)(intptr_t)op->fn)(comp, vr, (size_t)n, buf);
            if (status <= WARNING)
                for (int64_t j = 0; j < n; j++) reg[a[j]] = (double)buf[j];
            break;
        }
        case OP_SET_REAL: {
            double *buf = (double *)(intptr_t)op->buf;
            for (int64_t j = 0; j < n; j++) buf[j] = reg[a[j]];
            status = ((set_real_t)(intptr_t)op->fn)(comp, vr, (size_t)n, buf);
            break;
        }
        case OP_SET_INT: {   /* Python's int(x): truncation toward zero */
            int *buf = (int *)(intptr_t)op->buf;
            for (int64_t j = 0; j < n; j++) buf[j] = (int)reg[a[j]];
            status = ((set_int_t)(intptr_t)op->fn)(comp, vr, (size_t)n, buf);
            break;
        }
        case OP_SET_BOOL: {  /* int(bool(x)): NaN is true, as in Python */
            int *buf = (int *)(intptr_t)op->buf;
            for (int64_t j = 0; j < n; j++) buf[j] = reg[a[j]] != 0.0;
            status = ((set_int_t)(intptr_t)op->fn)(comp, vr, (size_t)n, buf);
            break;
        }
        case OP_DO_STEP:
            status = ((do_step_t)(intptr_t)op->fn)(comp, t, dt, 1);
            break;
        case OP_GET_STATE:   /* into a fresh state, as fmpy's getFMUstate asks for one */
            *(void **)(intptr_t)op->buf = NULL;
            status = ((get_state_t)(intptr_t)op->fn)(comp, (void **)(intptr_t)op->buf);
            break;
        case OP_SET_STATE:
            status = ((set_state_t)(intptr_t)op->fn)(comp, *(void **)(intptr_t)op->buf);
            break;
        case OP_FREE_STATE:   /* freed: the slot never again points at it, whatever the FMU does */
            status = ((get_state_t)(intptr_t)op->fn)(comp, (void **)(intptr_t)op->buf);
            if (status <= WARNING) *(void **)(intptr_t)op->buf = NULL;
            break;
        default:
            break;
        }
        if (checked(r, i, k, status, msgs0, errs0))
            return 1;
    }
    return 0;
}

/* numpy's max over a group: NaN propagates */
static double nan_max(double m, double x)
{
    if (isnan(m) || isnan(x)) return NAN;
    return x > m ? x : m;
}

/* _Iteration._peak: per unit group, scale = max(max(scale[g]), max(|y[g]|)) with Python's
 * max of two (the first unless the second is greater) */
static void peak(double *scale, const double *y, const int64_t *group, int64_t nconn, int64_t ngroups)
{
    for (int64_t g = 0; g < ngroups; g++) {
        double m1 = -INFINITY, m2 = -INFINITY;
        for (int64_t i = 0; i < nconn; i++)
            if (group[i] == g) {
                m1 = nan_max(m1, scale[i]);
                m2 = nan_max(m2, fabs(y[i]));
            }
        const double m = m2 > m1 ? m2 : m1;
        for (int64_t i = 0; i < nconn; i++)
            if (group[i] == g) scale[i] = m;
    }
}

/* the iterative scheme's step (_Iteration.step), returns the passes or 0 on an error */
static int64_t iterate(const run_t *r, const int64_t *hdr, const double *par, int64_t k, double t,
                       double dt)
{
    double *reg = r->reg;
    const int64_t nconn = hdr[H_NCONN], ngroups = hdr[H_NGROUPS], npairs = hdr[H_NPAIRS];
    double *u0 = reg + hdr[H_U0], *y = reg + hdr[H_Y], *yn = reg + hdr[H_YN], *u = reg + hdr[H_U];
    double *change = reg + hdr[H_CHANGE], *bound = reg + hdr[H_BOUND], *scale = reg + hdr[H_SCALE];
    const int64_t *looped = (const int64_t *)(intptr_t)hdr[H_LOOPED];
    const int64_t *group = (const int64_t *)(intptr_t)hdr[H_GROUP];
    const int64_t *pairs = (const int64_t *)(intptr_t)hdr[H_PAIRS];
    const double tolerance = par[0], abs_tolerance = par[1];

    if (exec_phase(r, PH_VALUES, k, t, dt)) return 0;
    peak(scale, u0, group, nconn, ngroups);
    if (exec_phase(r, PH_SAVE, k, t, dt)) return 0;
    if (exec_phase(r, PH_PASS, k, t, dt)) return 0;   /* the first pass: Jacobi */
    memcpy(y, yn, (size_t)nconn * sizeof *y);
    int64_t passes = 1;
    for (;;) {
        peak(scale, y, group, nconn, ngroups);
        if (exec_phase(r, PH_RESTORE, k, t, dt)) return 0;
        for (int64_t i = 0; i < nconn; i++)      /* the mean over the step */
            u[i] = looped[i] ? 0.5 * (u0[i] + y[i]) : u0[i];
        for (int64_t p = 0; p < npairs; p++) {   /* a value with its rate: start value, secant rate */
            const int64_t i = pairs[2 * p], j = pairs[2 * p + 1];
            u[i] = u0[i];
            u[j] = (y[i] - u0[i]) / dt;
        }
        if (exec_phase(r, PH_SETU, k, t, dt)) return 0;
        if (exec_phase(r, PH_PASS, k, t, dt)) return 0;
        passes++;
        int converged = 1;
        for (int64_t i = 0; i < nconn; i++) {
            change[i] = looped[i] ? fabs(yn[i] - y[i]) : 0.0;
            const double tb = tolerance * scale[i];
            bound[i] = (isnan(tb) || isnan(abs_tolerance)) ? NAN : (tb > abs_tolerance ? tb : abs_tolerance);
            if (!(change[i] <= bound[i])) converged = 0;
        }
        memcpy(y, yn, (size_t)nconn * sizeof *y);
        if (converged) break;
        if (passes >= hdr[H_MAX_ITER]) {
            r->err[E_STEP] = k;
            r->err[E_PASSES] = passes;
            r->err[E_OP] = -1;
            return -1;
        }
    }
    if (exec_phase(r, PH_FREE, k, t, dt)) return 0;
    return passes;
}

/* Steps k = 0 .. nsteps-1 from times[k] by steps[k]; rows[0] (t0) was recorded by Python.
 * Returns RUN_OK, RUN_CALL_FAILED or RUN_NO_CONVERGENCE (err[] says where). */
P3_EXPORT int64_t p3_run(const int64_t *ops, const int64_t *phase, const int64_t *hdr,
                         const double *par, const double *times, const double *steps,
                         double *reg, double *rows, int64_t *iterations,
                         int64_t *const *counts, const int64_t *comp, int64_t *err)
{
    run_t r = {(const op_t *)ops, phase, reg, rows, hdr[H_NCOLS], counts, comp, err};
    for (int64_t k = 0; k < hdr[H_NSTEPS]; k++) {
        const double t = times[k], dt = steps[k];
        if (hdr[H_SCHEME] == SCHEME_ITERATIVE) {
            const int64_t passes = iterate(&r, hdr, par, k, t, dt);
            if (passes == 0) return RUN_CALL_FAILED;
            if (passes < 0) return RUN_NO_CONVERGENCE;
            iterations[k] = passes;
        } else {
            if (exec_phase(&r, PH_PRE, k, t, dt) || exec_phase(&r, PH_STEP, k, t, dt)
                || exec_phase(&r, PH_POST, k, t, dt))
                return RUN_CALL_FAILED;
        }
        if (exec_phase(&r, PH_RECORD, k, t, dt)) return RUN_CALL_FAILED;
    }
    return RUN_OK;
}

/* the layout check: Python compares these with its own table widths */
P3_EXPORT int64_t p3_layout(int64_t what)
{
    switch (what) {
    case 0: return (int64_t)(sizeof(op_t) / sizeof(int64_t));
    case 1: return H_LEN;
    case 2: return PH_N;
    case 3: return E_LEN;
    default: return -1;
    }
}
