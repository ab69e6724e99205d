/* model_data.h of the wheelset FMU: all per-instance data, plain old data (the FMU state copies
 * it). */
#ifndef PLATE3DOF_MODEL_DATA_H
#define PLATE3DOF_MODEL_DATA_H

/* Two FMUs from this model.c: the force-coupled wheelset (Plate3dofWheelset: the axle-box
 * spring forces Q in) and, with WHEELSET_MOTION 1 in config.h, the motion-coupled one
 * (Plate3dofWheelsetSpring: it carries the two axle-box spring-dampers k, b itself and takes
 * the plate's body motion w, dw above them; plate3dof.motion_coupling). */
#ifndef WHEELSET_MOTION
#define WHEELSET_MOTION 0
#endif

/* discretisations kept per instance, keyed by the step size (as the plate's) */
#define N_DISCRETISATIONS 8
/* the cache counters index disc[]: a restored FMU state is checked (model_check_data, for the
 * glue that calls it) */
#define MODEL_CHECKS_DATA 1
/* the glue calls model_inputs_set(comp) whenever the host sets an input (model.h) */
#define MODEL_INPUTS_SET_HOOK 1

/* The wheelset built from its parameters: q = (z, theta), s = (q, qd),
 * M qdd + B qd + K q = F, F = Wc (k_c r + b_c dr) - Hq (Q - Q0) (deviations from statics);
 * motion: K, B also hold the springs' Hq diag(k) Hq^T, Hq diag(b) Hq^T and
 * F = Wc (k_c r + b_c dr) + Hq (k w + b dw). */
typedef struct {
    double p[N_PAR];          /* parameters, PAR_* order */
    double Wc[2][2];          /* column w = (1, -y_w) of wheel w at y = +e0 (L), -e0 (R) */
    double Hq[2][2];          /* column of axle box w at y = +y_L (L), -y_R (R) */
    double Minv[2];           /* 1/m_ws, 1/J_ws (M is diagonal: q at the wheelset's centre) */
    double K[2][2], B[2][2];  /* k_c Wc Wc^T, b_c Wc Wc^T, summed wheel by wheel */
    double A[4][4];           /* sd = A s + [0; M^-1] F */
    double Bj[4][2];          /* state jump per unit rail jump: [0; M^-1 Wc b_c] */
    double N0[2];             /* static wheel loads */
    double Q0[2];             /* static spring loads Q0_L, Q0_R */
    double unload_gain[2];    /* -1/N0, 0 where N0 = 0 */
    /* the output map y = C s + Dr r + Ddr dr + DQ Q + y0 (directional derivatives) */
    double C[N_OUT][4], Dr[N_OUT][2], Ddr[N_OUT][2];
#if WHEELSET_MOTION
    double Dw[N_OUT][2], Ddw[N_OUT][2];   /* ... + Dw w + Ddw dw (no jump: CS = ME) */
#else
    double DQ[N_OUT][2];
    double Jr[N_OUT][2];      /* co-simulation d y / d r through the jump rule: C Bj + Dr */
#endif
} WheelsetModel;

/* The exact step for one step size: s(dt) = Phi s + Gamma0 F0 + Gamma1 F1 + Gamma2 F2 with the
 * generalised force F(t_k + tau) = F0 + F1 tau + F2 tau^2 / 2 over the step (F2: the rails'
 * second derivatives ddr, issue 27; 0 for the first-order hold). */
typedef struct {
    double dt;
    double Phi[4][4], Gamma0[4][2], Gamma1[4][2], Gamma2[4][2];
} WheelsetDiscretisation;

/* Wheel lift-off (parameter unilateral): each wheel transmits max(0, N_w). A contact set (bit w
 * set: wheel w on the rail; WS_ALL_CLOSED the linear model) is a linear system of its own: the
 * closed wheels' Kelvin elements, the open wheels' static loads N0_w no longer carried. */
#define WS_SETS 4
#define WS_ALL_CLOSED 3
#define WS_DISC_SLOTS 2          /* interval lengths cached per set (the step's, its part) */

typedef struct {
    int valid;                   /* 0: not built yet for these parameters */
    double A[4][4];              /* sd = A s + [0; M^-1] F of the set */
    double h_sample;             /* s: 0.5 / (bound of the largest |eigenvalue|), or inf */
    int nDisc, nextDisc;
    WheelsetDiscretisation disc[WS_DISC_SLOTS];
} WheelsetContactSet;

typedef struct {
    int closed[2];               /* 1 on the rail, 0 lifted */
    double n_liftoff[2];         /* lift-offs so far */
    double t_flight[2];          /* s lifted so far (model exchange: up to t_open) */
    double t_open[2];            /* model exchange: when wheel w lifted (while lifted) */
} WheelsetContact;

typedef struct {
    WheelsetModel m;
    double s[4];              /* state (z, theta, dz, dtheta) at the current time, before any
                                 jump of the rail heights */
    double r_end[2];          /* what r held at the end of the last step (the jump rule) */
    /* issue 27: from a successful doStep until the master sets an input (model_inputs_set),
     * the outputs take the inputs at the end of their hold over that step (a generic master
     * records them then): held = 1, the step's dt, the rail's rate at its end */
    int held;
    double dt_held;
    double dr_end[2];
#if WHEELSET_MOTION
    double dw_last[2];        /* the dw input of the last step (the next step's a_w) */
    int have_dw_last;
    double a_w[2];            /* (dw_k - dw_k-1) / dt: w extrapolated quadratically when held */
#endif
#if WHEELSET_MOTION
    double w_end[2];          /* where the last step's ramp of w ended (a mismatch with the new
                                 w is ramped out over the next step, no jump) */
    int restart;              /* 1 from initialization to the first doStep: start_on_inputs
                                 takes the inputs present then (model_do_step) */
#endif
    WheelsetDiscretisation disc[N_DISCRETISATIONS];
    int nDisc, nextDisc;      /* valid entries; the slot the next new step size takes */
    WheelsetContact contact;  /* unilateral: the contact state */
    double tol;               /* N: the Zeno gate, 1e-9 max_w |N0_w| */
    WheelsetContactSet sets[WS_SETS];
} ModelData;

#endif
