/* plate_contact.h: the plate on unilateral supports (lift-off, issue 19) in C, the physics of
 * plate3dof.unilateral with no FMI.
 *
 * Support j transmits max(0, Q_j), Q_j = Q0_j - k_j delta_j - b_j (dw_j - dh_j) the linear
 * model's indicator (continuous in every contact set). Each of the 16 contact sets is a linear
 * system of its own: the closed supports' stiffness and damping, and the affine force
 * -sum_open Q0_j g_j (the weight no longer carried there). Co-simulation follows the exact
 * in-set solution through every event inside a step: the step is scanned in sample intervals
 * of at most 1/2 over a bound of the set's largest |eigenvalue| (per interval at most one
 * extremum of Q_j), each end by the exact step (cached per set and interval length), a zero of
 * Q_j bracketed there and refined by Brent's method on the exact solution (a fresh matrix
 * exponential per evaluation) to 1e-14 s. The Zeno rule of the library: a crossing counts once
 * Q_j has passed zero by more than tol = CONTACT_ZENO_TOL max_j |Q0_j| on the far side; zeros
 * within 1e-12 s of each other switch together; more than CONTACT_MAX_EVENTS events in one
 * step refuse it, and so does more work than CONTACT_MAX_WORK in its event searches. A pulling jump of h (J_j < 0) transmits no damper impulse.
 *
 * No globals, no heap, no printing: events go to the caller's callback.
 */
#ifndef PLATE3DOF_PLATE_CONTACT_H
#define PLATE3DOF_PLATE_CONTACT_H

#include "plate_model.h"

#define CONTACT_SETS 16          /* bit j set: support j closed; 15 = every support closed */
#define CONTACT_ALL_CLOSED 15
#define CONTACT_DISC_SLOTS 2     /* interval lengths cached per set (the step's, its part) */
#define CONTACT_ZENO_TOL 1e-9    /* plate3dof.unilateral: zeno_tol's default */
#define CONTACT_MAX_EVENTS 1000  /* plate3dof.unilateral: max_events' default */
/* The Zeno rule's bound on the work of one step (issue 33): the event searches of a step may
 * cost at most CONTACT_MAX_WORK sample intervals, a matrix exponential (each Brent evaluation,
 * each interval length not cached) counting CONTACT_WORK_EXP of them (a 12 x 12 exponential
 * against one interval's advance); past it the step is refused as a Zeno one. The budget,
 * 20,000 exponentials' worth, is about 0.8 s under ASan; a refused chattering step cost up to
 * 73,000 exponentials (2.8 s) before the searches shared their states, and the lift-off cases
 * use far less (a step of 1e6 s on ramped inputs with 107 events: 7,251 exponentials and
 * 46,000 intervals before; the undamped M5's 1000 events: 1,740 exponentials' worth). */
#define CONTACT_WORK_EXP 32
/* an exponential's squarings on top (about log2 ||A tau||, la_expm): one 12 x 12 product each,
 * an eighth of CONTACT_WORK_EXP or less; with parameters far from the physical ones (||A|| near
 * 1e46, the contract fuzzer's draws) an exponential squares 140 times, and a budget counting
 * exponentials alike let a step run 2.4 s (the wheelset's, model.c's WORK_SQUARING) */
#define CONTACT_WORK_SQUARING 4
#ifndef CONTACT_MAX_WORK
#define CONTACT_MAX_WORK (20000L * CONTACT_WORK_EXP)
#endif

typedef struct {
    int valid;                   /* 0: not built yet for these parameters */
    double A[6][6];              /* sd = A s + [0; Minv (G (kc h + bc dh) + f)] */
    double kc[4], bc[4];         /* k_j, b_j of the closed supports, 0 of the open ones */
    double f[3];                 /* -sum_open Q0_j g_j */
    int affine;                  /* f != 0 */
    double h_sample;             /* s: 0.5 / (bound of the largest |eigenvalue|), or inf */
    int nDisc, nextDisc;
    PlateDiscretisation disc[CONTACT_DISC_SLOTS];
} ContactSet;

/* what moves with the contacts (plain old data, part of the FMU state) */
typedef struct {
    int closed[4];               /* 1 closed, 0 open */
    double n_liftoff[4];         /* lift-offs so far */
    double t_flight[4];          /* s open so far (model exchange: up to t_open) */
    double t_open[4];            /* model exchange: when support j opened (while open) */
} ContactState;

typedef struct {
    double tol;                  /* N: the Zeno gate */
    ContactSet set[CONTACT_SETS];
} ContactSets;

typedef void (*ContactEventSink)(void *ctx, double t, int support, int closing);

/* parameters changed: drop every set, tol from the static loads */
void contact_reset_sets(const PlateModel *m, ContactSets *cs);

/* index of the set of closed[] */
int contact_index(const int closed[4]);

/* Q_j (the linear indicator) for state s and inputs h, dh */
void contact_Q(const PlateModel *m, const double s[6], const double h[4], const double dh[4],
               double Q[4]);

/* The inputs h, dh take effect at time t (a communication point): the damper-jump rule with
 * pulling jumps clipped (s in place, h_end = h), then each support's state by the sign of Q_j
 * beyond the gate (events at t to the sink, which may be NULL). */
void contact_apply(const PlateModel *m, const ContactSets *cs, ContactState *c, double s[6],
                   double h_end[4], const double h[4], const double dh[4], double t,
                   ContactEventSink sink, void *ctx);

/* Advance by dt from time t (after contact_apply) with input h + dh (t' - t), through every
 * event. d_dt: the linear model's discretisation for dt (the all-closed set without events is
 * bit for bit plate_step). Returns 0; 1 a state not finite, 2 more than CONTACT_MAX_EVENTS
 * events (the Zeno rule), 3 a matrix exponential overflowed, 4 the event searches' work past
 * CONTACT_MAX_WORK (the Zeno rule's bound); on error s, h_end, c untouched.
 * The sets' caches fill as needed (they depend on the parameters only). */
int contact_step(const PlateModel *m, ContactSets *cs, const PlateDiscretisation *d_dt,
                 ContactState *c, double s[6], double h_end[4], const double h[4],
                 const double dh[4], double t, double dt, ContactEventSink sink, void *ctx);

/* The continuous model of set closed[] (model exchange) */
void contact_derivatives(const PlateModel *m, ContactSets *cs, const int closed[4],
                         const double s[6], const double h[4], const double dh[4], double sd[6]);

/* dQ_j/dt along the flow of set closed[] (the input's rate held) */
void contact_rates(const PlateModel *m, ContactSets *cs, const int closed[4], const double s[6],
                   const double h[4], const double dh[4], double dQ[4]);

/* Outputs of the unilateral model: y of plate_outputs (already computed for s, h, dh) with the
 * accelerations from the forces transmitted where a support is open, and F_j (0 while open). */
void contact_outputs(const PlateModel *m, const int closed[4], double y[N_OUT], double F[4]);

/* Model exchange, set closed[]: d (r . qdd) / d known, r a row over the accelerations (e_a for
 * ddw.., g_j for ddw_j, gA for ddwA); known a state (state_k 0..5, in_j < 0) or an input
 * (in_j 0..3: h_j, or dh_j if rate). The other outputs are kinematic: the linear map's. */
double contact_acc_partial(const PlateModel *m, const int closed[4], const double r[3],
                           int state_k, int in_j, int rate);

#endif
