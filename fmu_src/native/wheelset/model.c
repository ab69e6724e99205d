/* model.c of the wheelset FMUs: one rigid wheelset with its two axle boxes on the rail
 * (bounce z, roll theta), the physics of the vehicle-system spec (issue 18, docs/native_wheelset.md)
 * and its FMI variables (config.h, generated from plate3dof.wheelset_variables).
 *
 * q = (z, theta), a point at lateral y (left positive) rises z - y theta. Deviations from the
 * static equilibrium: M qdd + B qd + K q = F with M = diag(m_ws, J_ws), K = k_c Wc Wc^T,
 * B = b_c Wc Wc^T, F = Wc (k_c r + b_c dr) - Hq (Q - Q0); Wc's columns (1, -e0), (1, e0) are the
 * wheels, Hq's (1, -y_L), (1, y_R) the axle boxes (an upward force f at y does the virtual work
 * f (dz - y dtheta), so its generalised force is (f, -y f)).
 *
 * Co-simulation: the exact step for inputs held over the step as r + dr (t - t_k) + ddr (t -
 * t_k)^2 / 2 (ddr the track source's ddh_j, issue 27; 0: the first-order hold) and Q constant
 * (the forces come with no rate): the augmented matrix exponential of linalg.c, as the plate's,
 * with one more exact term for the quadratic part. A rail height that differs from where the last step's hold ended, J = r - r_end,
 * is a step of r: the wheel damper passes the impulse b_c J, so qd jumps by M^-1 Wc b_c J (the
 * plate's damper-jump rule); a jump of Q gives no impulse. Outputs are right-continuous (just
 * after the inputs of the current time have acted). Model exchange: states (z, theta, dz,
 * dtheta), no jump.
 *
 * WHEELSET_MOTION 1 (the FMU Plate3dofWheelsetSpring, plate3dof.motion_coupling): the wheelset
 * carries the plate's two axle-box spring-dampers (k_L, k_R, b_L, b_R) and takes the plate's
 * body motion w, dw above them instead of the forces Q: K += Hq diag(k) Hq^T,
 * B += Hq diag(b) Hq^T, F = Wc (k_c r + b_c dr) + Hq (k w + b dw). w is another component's
 * state, so a continuous input: over a step it ramps from where the last step's ramp ended,
 * w_end, to w + dw dt (a mismatch is the master's sampling, not a step of the plate: no damper
 * jump), the rails keep the exact jump rule. Every output is that of the state before any
 * jump (co-simulation: where the last step ended), so the motions h, dh depend on no input and
 * a generic master reads them right straight after doStep.
 *
 * Parameter unilateral (wheel lift-off, issue 19; the plate's plate_contact.c transposed to the
 * wheelset): wheel w transmits max(0, N_w), N_w the linear force of the outputs. Co-simulation
 * follows the exact in-set solution through every event inside a step (sample intervals of at
 * most 1/2 over a bound of the set's largest |eigenvalue|, a zero of N_w bracketed there and
 * refined by root_brent on the exact solution to 1e-14 s), with plate3dof.unilateral's rules:
 * a crossing counts once N_w is past zero by more than 1e-9 max |N0| (the Zeno gate), zeros
 * within 1e-12 s switch together, more than 1000 events in one step refuse it, a pulling rail
 * jump (J < 0) transmits no damper impulse. Model exchange: event indicators zN_w = N_w, the
 * contact set switched in event mode (no state jump).
 *
 * Outputs as a generic master records them (issue 27): from a successful doStep until the host
 * sets an input, the outputs take the inputs at the end of their hold over that step: the rails
 * r + dr dt + ddr dt^2 / 2, dr + ddr dt (so the force wheelset shows no jump), Q as held; the
 * motion form's w extrapolated quadratically from its last two dw inputs, w + dw dt + a_w dt^2 / 2
 * and dw + a_w dt with a_w = (dw_k - dw_k-1) / dt (the first step: linearly). Once an input is
 * set the outputs use the set values again. C11, no globals, no heap, libm only. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "model.h"
#include "pyrepr.h"
#include "root_brent.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add: the same bits on every target */
#endif

#define STATE_FLUSH 1e-250     /* smaller state components are set to 0 (as the plate's) */
#define ZENO_TOL 1e-9          /* plate3dof.unilateral: zeno_tol's default */
#define MAX_EVENTS 1000        /* plate3dof.unilateral: max_events' default */
/* the Zeno rule's bound on the work of one step (plate_contact.h's CONTACT_MAX_WORK): its event
 * searches may cost MAX_WORK sample intervals, an 8 x 8 exponential counting WORK_EXP. A dropped
 * wheelset's 1000 events cost about 41,000 exponentials (a flight's Brent search spans the
 * rest of the step); the budget, 25,000 exponentials' worth, is about 0.5 s under ASan (at
 * 50,000 a campaign chunk's longest call took 1.7 s on a loaded machine: too near the 2 s) */
#define WORK_EXP 32
/* an exponential's squarings (about log2 ||A tau||, la_expm) on top: one 10 x 10 product each,
 * about an eighth of WORK_EXP under ASan (a DoStep of 16,282 exponentials with 536,076
 * squarings, parameters drawn by the contract fuzzer with ||A|| near 1e46 (s up to 143),
 * took 2.4 s and was answered OK: it now counts 3.5 times the budget) */
#define WORK_SQUARING 4
#ifndef MAX_WORK
#define MAX_WORK (25000L * WORK_EXP)
#endif
#define SIMULTANEOUS 1e-12     /* s: zeros closer than this switch together */

static const unsigned PAR_VR[N_PAR] = PAR_VRS;
static const unsigned OUT_VR[N_OUT] = OUT_VRS;
static const unsigned IN_VR[N_IN] = IN_VRS;

#define D (&comp->st.data)
#define V (comp->st.values)

#if WHEELSET_MOTION
typedef struct { double w[2], dw[2], r[2], dr[2], ddr[2]; } Inputs;
#else
typedef struct { double Q[2], r[2], dr[2], ddr[2]; } Inputs;
#endif

static Inputs inputs(const ModelInstance *comp) {
    Inputs u;
    for (int w = 0; w < 2; w++) {
#if WHEELSET_MOTION
        u.w[w] = comp->st.values[IN_VR[IN_w_L + w]];
        u.dw[w] = comp->st.values[IN_VR[IN_dw_L + w]];
#else
        u.Q[w] = comp->st.values[IN_VR[IN_Q_L + w]];
#endif
        u.r[w] = comp->st.values[IN_VR[IN_r_L + w]];
        u.dr[w] = comp->st.values[IN_VR[IN_dr_L + w]];
        u.ddr[w] = comp->st.values[IN_VR[IN_ddr_L + w]];
    }
    return u;
}

/* the rails' quadratic part over a step: F1 += Wc b_c ddr, F2 = Wc k_c ddr (the generalised
 * force's tau^2 / 2 coefficient); an open wheel (closed[w] = 0) contributes nothing */
static void rail_quadratic(const WheelsetModel *m, const double ddr[2], const int *closed,
                           double F1[2], double F2[2]) {
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    for (int a = 0; a < 2; a++) {
        double f1 = 0.0, f2 = 0.0;
        for (int w = 0; w < 2; w++)
            if (!closed || closed[w]) {
                f1 += m->Wc[a][w] * (bc * ddr[w]);
                f2 += m->Wc[a][w] * (kc * ddr[w]);
            }
        F1[a] += f1;
        F2[a] = f2;
    }
}

static Inputs output_inputs(const ModelInstance *comp);   /* the outputs' inputs (issue 27) */

/* ---- the model from its parameters ------------------------------------------------------- */

/* "parameter NAME = VALUE breaks the rule: RULE", the text of the library's ParameterError */
static bool fail_rule(char *msg, size_t len, int i, double value, const char *rule) {
    char v[32];
    py_repr(value, v, sizeof v);
    snprintf(msg, len, "parameter %s = %s breaks the rule: %s", VARIABLES[PAR_VR[i]].name, v, rule);
    return false;
}

/* The rules of plate3dof.wheelset.validate_wheelset, in its order and words. */
static bool build(WheelsetModel *m, const double p[N_PAR], char *msg, size_t len) {
    memcpy(m->p, p, sizeof m->p);
    for (int i = 0; i < N_PAR; i++)
        if (!isfinite(p[i])) return fail_rule(msg, len, i, p[i], "must be finite");
    static const struct { int i; const char *rule; } positive[] = {
        {PAR_m_ws, "m_ws > 0 (mass matrix positive definite)"},
        {PAR_J_ws, "J_ws > 0 (mass matrix positive definite)"},
        {PAR_e0, "e0 > 0 (lateral distances are positive lengths)"},
        {PAR_y_L, "y_L > 0 (lateral distances are positive lengths)"},
        {PAR_y_R, "y_R > 0 (lateral distances are positive lengths)"},
        {PAR_k_c, "k_c > 0 (the wheelset stands on its wheel-rail contacts)"}};
    for (size_t k = 0; k < sizeof positive / sizeof positive[0]; k++)
        if (p[positive[k].i] <= 0)
            return fail_rule(msg, len, positive[k].i, p[positive[k].i], positive[k].rule);
    if (p[PAR_b_c] < 0) return fail_rule(msg, len, PAR_b_c, p[PAR_b_c], "b_c >= 0");
    if (p[PAR_g] < 0) return fail_rule(msg, len, PAR_g, p[PAR_g], "g >= 0");
#if WHEELSET_MOTION
    /* plate3dof.motion_coupling.spring_wheelset_system: k, b two finite values >= 0 */
    static const struct { int i; const char *rule; } springs[] = {
        {PAR_k_L, "k_L >= 0 (axle-box spring stiffness)"},
        {PAR_k_R, "k_R >= 0 (axle-box spring stiffness)"},
        {PAR_b_L, "b_L >= 0 (axle-box damping)"},
        {PAR_b_R, "b_R >= 0 (axle-box damping)"}};
    for (size_t k = 0; k < sizeof springs / sizeof springs[0]; k++)
        if (p[springs[k].i] < 0)
            return fail_rule(msg, len, springs[k].i, p[springs[k].i], springs[k].rule);
    const double ks[2] = {p[PAR_k_L], p[PAR_k_R]}, bs[2] = {p[PAR_b_L], p[PAR_b_R]};
#endif
    const double e0 = p[PAR_e0], kc = p[PAR_k_c], bc = p[PAR_b_c];
    const double yL = p[PAR_y_L], yR = p[PAR_y_R], Q0L = p[PAR_Q0_L], Q0R = p[PAR_Q0_R];
    /* statics: N0_L + N0_R = Q0_L + Q0_R + m_ws g, e0 (N0_L - N0_R) = y_L Q0_L - y_R Q0_R */
    const double sum = Q0L + Q0R + p[PAR_m_ws] * p[PAR_g], diff = (yL * Q0L - yR * Q0R) / e0;
    m->N0[0] = 0.5 * (sum + diff);
    m->N0[1] = 0.5 * (sum - diff);
    m->Q0[0] = Q0L;
    m->Q0[1] = Q0R;
    /* N0 may have any sign (Q0 may: a spring in tension); unloading is 0 where N0 = 0, as in
     * the library, and a wheel with N0 < 0 shows contact_lost from the start */
    const double yw[2] = {e0, -e0}, ya[2] = {yL, -yR};
    for (int w = 0; w < 2; w++) {
        m->Wc[0][w] = 1.0;
        m->Wc[1][w] = -yw[w];
        m->Hq[0][w] = 1.0;
        m->Hq[1][w] = -ya[w];
    }
    m->Minv[0] = 1.0 / p[PAR_m_ws];
    m->Minv[1] = 1.0 / p[PAR_J_ws];
    for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++) {
            double sk = 0.0, sb = 0.0;
            for (int w = 0; w < 2; w++) {
                sk += kc * (m->Wc[a][w] * m->Wc[b][w]);
                sb += bc * (m->Wc[a][w] * m->Wc[b][w]);
            }
#if WHEELSET_MOTION
            /* the axle-box springs between the axle boxes and the plate's body */
            double ssk = 0.0, ssb = 0.0;
            for (int w = 0; w < 2; w++) {
                ssk += ks[w] * (m->Hq[a][w] * m->Hq[b][w]);
                ssb += bs[w] * (m->Hq[a][w] * m->Hq[b][w]);
            }
            sk += ssk;
            sb += ssb;
#endif
            m->K[a][b] = sk;
            m->B[a][b] = sb;
        }
    memset(m->A, 0, sizeof m->A);
    memset(m->Bj, 0, sizeof m->Bj);
    for (int i = 0; i < 2; i++) {
        m->A[i][2 + i] = 1.0;
        for (int j = 0; j < 2; j++) {
            m->A[2 + i][j] = -m->Minv[i] * m->K[i][j];
            m->A[2 + i][2 + j] = -m->Minv[i] * m->B[i][j];
        }
        for (int w = 0; w < 2; w++) m->Bj[2 + i][w] = m->Minv[i] * (m->Wc[i][w] * bc);
    }
    /* the output map (for the directional derivatives; the outputs themselves are computed
     * from their meaning in outputs()) */
    memset(m->C, 0, sizeof m->C);
    memset(m->Dr, 0, sizeof m->Dr);
    memset(m->Ddr, 0, sizeof m->Ddr);
#if WHEELSET_MOTION
    memset(m->Dw, 0, sizeof m->Dw);
    memset(m->Ddw, 0, sizeof m->Ddw);
#else
    memset(m->DQ, 0, sizeof m->DQ);
#endif
    for (int i = 0; i < 2; i++) {
        m->C[OUT_z + i][i] = 1.0;
        m->C[OUT_dz + i][2 + i] = 1.0;
        for (int c = 0; c < 4; c++) m->C[OUT_ddz + i][c] = m->A[2 + i][c];
        for (int w = 0; w < 2; w++) {
            m->Dr[OUT_ddz + i][w] = m->Minv[i] * (m->Wc[i][w] * kc);
            m->Ddr[OUT_ddz + i][w] = m->Minv[i] * (m->Wc[i][w] * bc);
#if WHEELSET_MOTION
            m->Dw[OUT_ddz + i][w] = m->Minv[i] * (m->Hq[i][w] * ks[w]);
            m->Ddw[OUT_ddz + i][w] = m->Minv[i] * (m->Hq[i][w] * bs[w]);
#else
            m->DQ[OUT_ddz + i][w] = -m->Minv[i] * m->Hq[i][w];
#endif
        }
    }
    for (int w = 0; w < 2; w++) {
        for (int a = 0; a < 2; a++) {
            m->C[OUT_h_L + w][a] = m->Hq[a][w];
            m->C[OUT_dh_L + w][2 + a] = m->Hq[a][w];
            m->C[OUT_N_L + w][a] = -kc * m->Wc[a][w];
            m->C[OUT_N_L + w][2 + a] = -bc * m->Wc[a][w];
#if WHEELSET_MOTION   /* S = -k (w - h) - b (dw - dh) */
            m->C[OUT_S_L + w][a] = ks[w] * m->Hq[a][w];
            m->C[OUT_S_L + w][2 + a] = bs[w] * m->Hq[a][w];
#endif
        }
#if WHEELSET_MOTION
        m->Dw[OUT_S_L + w][w] = -ks[w];
        m->Ddw[OUT_S_L + w][w] = -bs[w];
#endif
        m->Dr[OUT_N_L + w][w] = kc;
        m->Ddr[OUT_N_L + w][w] = bc;
        const double gain = m->N0[w] != 0 ? -1.0 / m->N0[w] : 0.0;   /* -(N - N0) / N0 */
        m->unload_gain[w] = gain;
        for (int c = 0; c < 4; c++) m->C[OUT_unload_L + w][c] = gain * m->C[OUT_N_L + w][c];
        m->Dr[OUT_unload_L + w][w] = gain * kc;
        m->Ddr[OUT_unload_L + w][w] = gain * bc;
    }
#if !WHEELSET_MOTION
    for (int i = 0; i < N_OUT; i++)
        for (int w = 0; w < 2; w++) {
            double s = m->Dr[i][w];
            for (int c = 0; c < 4; c++) s += m->C[i][c] * m->Bj[c][w];
            m->Jr[i][w] = s;
        }
#endif
    /* magnitudes beyond the double range overflow a derived matrix: refuse rather than
     * compute inf/nan later */
    const double *all = (const double *)m;
    for (size_t k = 0; k < sizeof *m / sizeof(double); k++)
        if (!isfinite(all[k])) {
            snprintf(msg, len, "parameter set gives a non-finite derived matrix (inf or nan in "
                     "double precision): the magnitudes are too extreme");
            return false;
        }
    return true;
}

#if WHEELSET_MOTION
/* F = Wc (k_c r + b_c dr) + Hq (k w + b dw), F1 = Wc k_c dr + Hq k dw: the generalised force
 * and its rate for the inputs held as r + dr tau, w + dw tau */
static void forces_motion(const WheelsetModel *m, const double w[2], const double dw[2],
                          const double r[2], const double dr[2], double F0[2], double F1[2]) {
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    const double ks[2] = {m->p[PAR_k_L], m->p[PAR_k_R]}, bs[2] = {m->p[PAR_b_L], m->p[PAR_b_R]};
    for (int a = 0; a < 2; a++) {
        double f = 0.0, f1 = 0.0;
        for (int j = 0; j < 2; j++) {
            f += m->Wc[a][j] * (kc * r[j] + bc * dr[j]) + m->Hq[a][j] * (ks[j] * w[j] + bs[j] * dw[j]);
            f1 += m->Wc[a][j] * (kc * dr[j]) + m->Hq[a][j] * (ks[j] * dw[j]);
        }
        F0[a] = f;
        F1[a] = f1;
    }
}

static void forces(const WheelsetModel *m, const Inputs *u, double F0[2], double F1[2]) {
    forces_motion(m, u->w, u->dw, u->r, u->dr, F0, F1);
}
#else
/* F = Wc (k_c r + b_c dr) - Hq (Q - Q0), F1 = Wc k_c dr: the generalised force and its rate */
static void forces(const WheelsetModel *m, const Inputs *u, double F0[2], double F1[2]) {
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    for (int a = 0; a < 2; a++) {
        double f = 0.0, f1 = 0.0;
        for (int w = 0; w < 2; w++) {
            f += m->Wc[a][w] * (kc * u->r[w] + bc * u->dr[w]) -
                 m->Hq[a][w] * (u->Q[w] - m->Q0[w]);
            f1 += m->Wc[a][w] * (kc * u->dr[w]);
        }
        F0[a] = f;
        F1[a] = f1;
    }
}
#endif

/* the state just after the rail heights r act at the current time: qd jumps by Bj (r - r_end) */
static void post_jump(const WheelsetModel *m, const double s[4], const double r_end[2],
                      const double r[2], double sp[4]) {
    const double J[2] = {r[0] - r_end[0], r[1] - r_end[1]};
    for (int c = 0; c < 4; c++) sp[c] = s[c] + (m->Bj[c][0] * J[0] + m->Bj[c][1] * J[1]);
}

static void derivatives(const WheelsetModel *m, const double s[4], const Inputs *u, double sd[4]) {
    double F0[2], F1[2];
    forces(m, u, F0, F1);
    for (int i = 0; i < 2; i++) {
        sd[i] = s[2 + i];
        double acc = 0.0;
        for (int c = 0; c < 4; c++) acc += m->A[2 + i][c] * s[c];
        sd[2 + i] = acc + m->Minv[i] * F0[i];
    }
}

/* every output from its meaning, for state s (post-jump in co-simulation) and inputs u */
static void set_derivatives(ModelInstance *comp, const int closed[2], const double s[4],
                            const Inputs *u, double sd[4]);

/* every output from its meaning, for state s (post-jump in co-simulation) and inputs u; closed:
 * the contact set (unilateral), NULL the linear model */
static void outputs(ModelInstance *comp, const double s[4], const Inputs *u, const int *closed) {
    const WheelsetModel *m = &D->m;
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    double sd[4], y[N_OUT];
    if (closed) set_derivatives(comp, closed, s, u, sd);
    else derivatives(m, s, u, sd);
    for (int i = 0; i < 2; i++) {
        y[OUT_z + i] = s[i];
        y[OUT_dz + i] = s[2 + i];
        y[OUT_ddz + i] = sd[2 + i];
    }
    bool lost = false;
    for (int w = 0; w < 2; w++) {
        const double hw = m->Hq[0][w] * s[0] + m->Hq[1][w] * s[1];     /* axle box */
        const double dhw = m->Hq[0][w] * s[2] + m->Hq[1][w] * s[3];
        const double uw = m->Wc[0][w] * s[0] + m->Wc[1][w] * s[1];     /* wheel */
        const double duw = m->Wc[0][w] * s[2] + m->Wc[1][w] * s[3];
        const double dN = kc * (u->r[w] - uw) + bc * (u->dr[w] - duw);
        y[OUT_h_L + w] = hw;
        y[OUT_dh_L + w] = dhw;
        y[OUT_N_L + w] = m->N0[w] + dN;
        y[OUT_unload_L + w] = m->unload_gain[w] * dN;
        lost |= y[OUT_N_L + w] < 0;
#if WHEELSET_MOTION
        y[OUT_S_L + w] = -m->p[PAR_k_L + w] * (u->w[w] - hw) - m->p[PAR_b_L + w] * (u->dw[w] - dhw);
#endif
    }
    for (int i = 0; i < N_OUT; i++) V[OUT_VR[i]] = y[i];
    V[vr_contact_lost] = lost ? 1.0 : 0.0;
    const WheelsetContact *c = &D->contact;
    for (int w = 0; w < 2; w++) {
        const bool on = !closed || closed[w];
        V[vr_contact_L + w] = on ? 1.0 : 0.0;
        V[vr_F_L + w] = on ? y[OUT_N_L + w] : 0.0;
        V[vr_n_liftoff_L + w] = c->n_liftoff[w];
        V[vr_t_flight_L + w] = c->t_flight[w] +
            (closed && comp->type == ModelExchange && !closed[w] ? comp->st.time - c->t_open[w]
                                                                 : 0.0);
        V[vr_zN_L + w] = closed ? y[OUT_N_L + w] : 1.0;
    }
}

/* ---- wheel lift-off (parameter unilateral) ------------------------------------------------- */

static int discretise_A(const WheelsetModel *m, const double A[4][4], double dt,
                        WheelsetDiscretisation *d, int *squarings);

static bool unilateral(const ModelInstance *comp) { return comp->st.values[vr_unilateral] != 0.0; }

static int set_index(const int closed[2]) { return (closed[0] ? 1 : 0) | (closed[1] ? 2 : 0); }

/* the largest eigenvalue of Minv X, Minv diagonal positive, X symmetric PSD (real, >= 0) */
static double largest_eig2(const double Minv[2], const double X[2][2]) {
    const double a = Minv[0] * X[0][0], b = Minv[0] * X[0][1], c = Minv[1] * X[1][0],
                 d = Minv[1] * X[1][1], h = 0.5 * (a + d);
    return h + sqrt(fmax(h * h - (a * d - b * c), 0.0));
}

/* K, B of contact set i: the closed wheels' Kelvin elements (the linear model's in the closed
 * set) */
static void set_KB(const WheelsetModel *m, int i, double K[2][2], double B[2][2]) {
    if (i == WS_ALL_CLOSED) {
        memcpy(K, m->K, sizeof(double) * 4);
        memcpy(B, m->B, sizeof(double) * 4);
        return;
    }
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++) {
            double sk = 0.0, sb = 0.0;
            for (int w = 0; w < 2; w++)
                if ((i >> w) & 1) {
                    sk += kc * (m->Wc[a][w] * m->Wc[b][w]);
                    sb += bc * (m->Wc[a][w] * m->Wc[b][w]);
                }
#if WHEELSET_MOTION   /* the axle-box springs stay whatever the wheels do */
            for (int w = 0; w < 2; w++) {
                sk += m->p[PAR_k_L + w] * (m->Hq[a][w] * m->Hq[b][w]);
                sb += m->p[PAR_b_L + w] * (m->Hq[a][w] * m->Hq[b][w]);
            }
#endif
            K[a][b] = sk;
            B[a][b] = sb;
        }
}

/* the set of index i, built on first use (the all-closed set is the linear model's A) */
static const WheelsetContactSet *get_set(ModelData *data, int i) {
    WheelsetContactSet *st = &data->sets[i];
    if (st->valid) return st;
    const WheelsetModel *m = &data->m;
    memset(st, 0, sizeof *st);
    double K[2][2], B[2][2];
    set_KB(m, i, K, B);
    if (i == WS_ALL_CLOSED) {
        memcpy(st->A, m->A, sizeof st->A);
    } else {
        for (int r = 0; r < 2; r++) {
            st->A[r][2 + r] = 1.0;
            for (int c = 0; c < 2; c++) {
                st->A[2 + r][c] = -m->Minv[r] * K[r][c];
                st->A[2 + r][2 + c] = -m->Minv[r] * B[r][c];
            }
        }
    }
    /* |lambda| of lambda^2 m + lambda b + k = 0 is at most max(sqrt(eig Minv K), eig Minv B) */
    const double rho = fmax(sqrt(largest_eig2(m->Minv, K)), largest_eig2(m->Minv, B));
    st->h_sample = rho > 0 ? 0.5 / rho : INFINITY;
    st->valid = 1;
    return st;
}

/* the set's generalised force from the linear model's F0 + F1 tau: an open wheel's Kelvin
 * element pushes no more and its static load N0_w is no longer carried (F -= Wc_w N_w's part) */
static void set_forces(const WheelsetModel *m, const int closed[2], const double r[2],
                       const double dr[2], double F0[2], double F1[2]) {
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    for (int w = 0; w < 2; w++)
        if (!closed[w])
            for (int a = 0; a < 2; a++) {
                F0[a] -= m->Wc[a][w] * ((kc * r[w] + bc * dr[w]) + m->N0[w]);
                F1[a] -= m->Wc[a][w] * (kc * dr[w]);
            }
}

/* ... and the quadratic rail's part (rail_quadratic's F1, F2 of every wheel): an open wheel's
 * b_c ddr leaves F1, its k_c ddr F2 */
static void set_forces_quadratic(const WheelsetModel *m, const int closed[2], const double ddr[2],
                                 double F1[2], double F2[2]) {
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    for (int w = 0; w < 2; w++)
        if (!closed[w])
            for (int a = 0; a < 2; a++) {
                F1[a] -= m->Wc[a][w] * (bc * ddr[w]);
                F2[a] -= m->Wc[a][w] * (kc * ddr[w]);
            }
}

static void set_derivatives(ModelInstance *comp, const int closed[2], const double s[4],
                            const Inputs *u, double sd[4]) {
    const int i = set_index(closed);
    if (i == WS_ALL_CLOSED) {   /* the linear model, bit for bit */
        derivatives(&D->m, s, u, sd);
        return;
    }
    const WheelsetContactSet *st = get_set(D, i);
    double F0[2], F1[2];
    forces(&D->m, u, F0, F1);
    set_forces(&D->m, closed, u->r, u->dr, F0, F1);
    for (int r = 0; r < 2; r++) {
        sd[r] = s[2 + r];
        double acc = 0.0;
        for (int c = 0; c < 4; c++) acc += st->A[2 + r][c] * s[c];
        sd[2 + r] = acc + D->m.Minv[r] * F0[r];
    }
}

/* N_w (outputs()' expression) for state s and rail r, dr */
static double wheel_N(const WheelsetModel *m, const double s[4], const double r[2],
                      const double dr[2], int w) {
    const double uw = m->Wc[0][w] * s[0] + m->Wc[1][w] * s[1];
    const double duw = m->Wc[0][w] * s[2] + m->Wc[1][w] * s[3];
    return m->N0[w] + (m->p[PAR_k_c] * (r[w] - uw) + m->p[PAR_b_c] * (dr[w] - duw));
}

/* dN_w/dt along set st's flow with the set's force F, the rail's rate dr and its rate ddr (NULL:
 * the rate held) */
static double wheel_dN(const WheelsetModel *m, const WheelsetContactSet *st, const double s[4],
                       const double F[2], const double dr[2], const double *ddr, int w) {
    double sd[4];
    for (int r = 0; r < 2; r++) {
        sd[r] = s[2 + r];
        double acc = 0.0;
        for (int c = 0; c < 4; c++) acc += st->A[2 + r][c] * s[c];
        sd[2 + r] = acc + m->Minv[r] * F[r];
    }
    const double duw = m->Wc[0][w] * sd[0] + m->Wc[1][w] * sd[1];
    const double dduw = m->Wc[0][w] * sd[2] + m->Wc[1][w] * sd[3];
    return (m->p[PAR_k_c] * (dr[w] - duw) - m->p[PAR_b_c] * dduw) +
           (ddr ? m->p[PAR_b_c] * ddr[w] : 0.0);
}

/* s_out after d->dt from s under F0 + F1 tau + F2 tau^2 / 2: model_do_step's arithmetic */
static int advance(const WheelsetDiscretisation *d, const double s[4], const double F0[2],
                   const double F1[2], const double F2[2], double s_out[4]) {
    int finite = 1;
    for (int i = 0; i < 4; i++) {
        double a = 0.0, b = 0.0, c = 0.0, e = 0.0;
        for (int k = 0; k < 4; k++) a += d->Phi[i][k] * s[k];
        for (int k = 0; k < 2; k++) b += d->Gamma0[i][k] * F0[k];
        for (int k = 0; k < 2; k++) c += d->Gamma1[i][k] * F1[k];
        for (int k = 0; k < 2; k++) e += d->Gamma2[i][k] * F2[k];
        s_out[i] = ((a + b) + c) + e;
        if (fabs(s_out[i]) < STATE_FLUSH) s_out[i] = 0.0;
        finite &= isfinite(s_out[i]) != 0;
    }
    return !finite;
}

/* a fresh exponential of the scan, counted against the step's budget by its cost: WORK_EXP and
 * WORK_SQUARING for each of its squarings */
static int counted_A(const WheelsetModel *m, const double A[4][4], double dt,
                     WheelsetDiscretisation *d, long *work) {
    int squarings = 0;
    const int bad = discretise_A(m, A, dt, d, &squarings);
    *work += WORK_EXP + WORK_SQUARING * (long)squarings;
    return bad;
}

/* the cached discretisation of set i for length tau (the linear model's d_dt for the closed set) */
static const WheelsetDiscretisation *set_disc(ModelData *data, int i, double tau,
                                              const WheelsetDiscretisation *d_dt, long *work) {
    if (i == WS_ALL_CLOSED && d_dt && d_dt->dt == tau) return d_dt;
    WheelsetContactSet *st = &data->sets[i];
    for (int k = 0; k < st->nDisc; k++)
        if (st->disc[k].dt == tau) return &st->disc[k];
    WheelsetDiscretisation fresh;
    if (counted_A(&data->m, st->A, tau, &fresh, work)) return NULL;
    WheelsetDiscretisation *slot = &st->disc[st->nextDisc];
    *slot = fresh;
    st->nextDisc = (st->nextDisc + 1) % WS_DISC_SLOTS;
    if (st->nDisc < WS_DISC_SLOTS) st->nDisc++;
    return slot;
}

#define RUN_MEMO 64            /* states kept per run: more than one Brent search evaluates */
typedef struct {   /* a ring of the states computed last (not cleared: n counts the valid ones) */
    int n, next;
    double x[RUN_MEMO], s[RUN_MEMO][4];
} Memo;
typedef struct {   /* the exact solution of one set from s0 (force F0 + F1 x + F2 x^2 / 2, rail
                    * r0 + dr x + ddr x^2 / 2) */
    const WheelsetModel *m;
    const WheelsetContactSet *st;
    const double *s0, *F0, *F1, *F2, *r0, *dr, *ddr;
    int e, which, fail;
    double sigma;
    long *work;                  /* the step's work so far (sample intervals) */
    Memo *memo;                  /* the states computed last */
} Run;


/* the state at x of the run; a state computed at x is given again, not recomputed (the two
 * wheels' Brent searches on one solution, alike for a level wheelset, repeat their iterates) */
static int run_state(Run *r, double x, double s[4]) {
    if (x == 0.0) {
        memcpy(s, r->s0, 4 * sizeof(double));
        return 0;
    }
    Memo *mo = r->memo;
    for (int i = 0; i < mo->n; i++)
        if (mo->x[i] == x) {
            memcpy(s, mo->s[i], 4 * sizeof(double));
            return 0;
        }
    WheelsetDiscretisation d;
    if (counted_A(r->m, r->st->A, x, &d, r->work) || advance(&d, r->s0, r->F0, r->F1, r->F2, s)) {
        r->fail = 1;
        return 1;
    }
    mo->x[mo->next] = x;
    memcpy(mo->s[mo->next], s, 4 * sizeof(double));
    mo->next = (mo->next + 1) % RUN_MEMO;
    if (mo->n < RUN_MEMO) mo->n++;
    return 0;
}

/* sigma_e N_e (which = 0) or sigma_e dN_e/dt (which = 1) at x */
static double run_f(Run *r, double x, int which) {
    double s[4], rail[2], F[2], rate[2];
    if (run_state(r, x, s)) return 0.0;
    for (int w = 0; w < 2; w++) {
        rail[w] = (r->r0[w] + r->dr[w] * x) + 0.5 * r->ddr[w] * (x * x);
        rate[w] = r->dr[w] + r->ddr[w] * x;
        F[w] = (r->F0[w] + r->F1[w] * x) + 0.5 * r->F2[w] * (x * x);
    }
    return r->sigma * (which ? wheel_dN(r->m, r->st, s, F, rate, r->ddr, r->e)
                             : wheel_N(r->m, s, rail, rate, r->e));
}

static double root_fn(void *ctx, double x) {
    Run *r = (Run *)ctx;
    return run_f(r, x, r->which);
}

/* the sample interval [a, b] of the scan (N, g: sigma N_w and its rate at a and b): roots[w]
 * the far side of wheel w's zero, INFINITY where none; -1 failure, 0 none, 1 some */
static int interval_roots(Run *run, const double sigma[2], double tol, double a, double b,
                          const double Na[2], const double ga[2], const double Nb[2],
                          const double gb[2], const double last_ok[2], double roots[2]) {
    int any = 0, quiet = 1;
    roots[0] = roots[1] = INFINITY;
    for (int w = 0; w < 2; w++) {
        int dip = ga[w] < 0 && gb[w] > 0;
        double low = dip ? fmax(Na[w] + 2 * (b - a) * ga[w], Nb[w] - 2 * (b - a) * gb[w])
                         : fmin(Na[w], Nb[w]);
        if (!(low > -tol && Na[w] >= 0 && Nb[w] >= 0)) quiet = 0;
    }
    if (quiet) return 0;
    double t_first = INFINITY;   /* the earliest root so far */
    for (int w = 0; w < 2; w++) {
        run->e = w;
        run->sigma = sigma[w];
        double x_bad = -1.0, f_bad = 0.0;
        if (Nb[w] < -tol) {
            x_bad = b;
            f_bad = Nb[w];
        } else if (ga[w] < 0 && gb[w] > 0 && Na[w] > -tol) {   /* a dip inside */
            run->which = 1;
            double xm = root_brent(root_fn, run, &run->fail, a, b, ga[w], gb[w]);
            run->which = 0;
            double fm = run_f(run, xm, 0);
            if (run->fail) return -1;
            if (fm < -tol) { x_bad = xm; f_bad = fm; }
        }
        if (x_bad >= 0) {
            const double l = last_ok[w], t_c = t_first + SIMULTANEOUS;
            double fl = 0.0, l0 = l;
            if (l < 0 && Na[w] > -tol && ga[w] > 0 && gb[w] < 0) {
                /* below 0 since the start only by less than the gate (a support switched at
                 * the run's start: its own event's rounding), then a maximum: the zero the
                 * crossing counts from is after it, not the start (else one step and two half
                 * steps counted a lift-off apart: a landing and lift-off again at the event) */
                run->which = 1;
                const double xM = root_brent(root_fn, run, &run->fail, a, b, ga[w], gb[w]);
                run->which = 0;
                fl = run_f(run, xM, 0);
                if (run->fail) return -1;
                if (fl >= 0) l0 = xM;
            }
            if (l0 < 0) roots[w] = 0.0;   /* past zero since the start */
            else if (l0 != l) {
                roots[w] = root_far(root_fn, run, &run->fail, l0, x_bad, fl, f_bad);
                if (run->fail) return -1;
            }
            else if (l == a && l < t_c && t_c < x_bad && run_f(run, t_c, 0) > 0) {
                /* the zero unique in one sample interval and still ahead after the earliest
                 * root: this wheel does not switch there, its search is spared */
                if (run->fail) return -1;
                roots[w] = x_bad;
            } else {
                roots[w] = root_far(root_fn, run, &run->fail, l, x_bad, run_f(run, l, 0), f_bad);
                if (run->fail) return -1;
            }
            t_first = fmin(t_first, roots[w]);
            any = 1;
        }
    }
    return any;
}

/* the first of the roots and those within SIMULTANEOUS of it: the event's time, who, state */
static int take_event(Run *run, const double roots[2], double *x_ev, double s_ev[4], int *who) {
    double t_first = fmin(roots[0], roots[1]), t = -INFINITY;
    *who = 0;
    for (int w = 0; w < 2; w++)
        if (roots[w] <= t_first + SIMULTANEOUS) { *who |= 1 << w; t = fmax(t, roots[w]); }
    *x_ev = t;
    return run_state(run, t, s_ev) ? -1 : 1;
}

/* sigma N_w and sigma dN_w/dt at state s, x into the run (rail r0 + dr x + ddr x^2 / 2, force
 * F0 + F1 x + F2 x^2 / 2) */
static void signed_N(const WheelsetModel *m, const WheelsetContactSet *st, const double sigma[2],
                     const double s[4], const double r0[2], const double dr[2],
                     const double ddr[2], const double F0[2], const double F1[2],
                     const double F2[2], double x, double N[2], double g[2]) {
    double rail[2], F[2], rate[2];
    for (int w = 0; w < 2; w++) {
        rail[w] = x == 0.0 ? r0[w] : (r0[w] + dr[w] * x) + 0.5 * ddr[w] * (x * x);
        rate[w] = x == 0.0 ? dr[w] : dr[w] + ddr[w] * x;
        F[w] = x == 0.0 ? F0[w] : (F0[w] + F1[w] * x) + 0.5 * F2[w] * (x * x);
    }
    for (int w = 0; w < 2; w++) {
        N[w] = sigma[w] * wheel_N(m, s, rail, rate, w);
        g[w] = sigma[w] * wheel_dN(m, st, s, F, rate, ddr, w);
    }
}

/* the force F0 + F1 x + F2 x^2 / 2 at a, as the coefficients from there (Fa, Fa1) */
static void force_at(const double F0[2], const double F1[2], const double F2[2], double a,
                     double Fa[2], double Fa1[2]) {
    for (int w = 0; w < 2; w++) {
        Fa[w] = a == 0.0 ? F0[w] : (F0[w] + F1[w] * a) + 0.5 * F2[w] * (a * a);
        Fa1[w] = a == 0.0 ? F1[w] : F1[w] + F2[w] * a;
    }
}

/* the state at L with no event: one exact step from s0 (the linear step itself in the closed
 * set for the step's first part) */
static int rest_in_one(ModelData *data, int idx, const WheelsetContactSet *st, const double s0[4],
                       const double F0[2], const double F1[2], const double F2[2], double L,
                       int first, const WheelsetDiscretisation *d_dt, long *work, double s_end[4]) {
    const WheelsetDiscretisation *d;
    WheelsetDiscretisation fresh;
    if (first) d = set_disc(data, idx, L, d_dt, work);
    else d = counted_A(&data->m, st->A, L, &fresh, work) ? NULL : &fresh;
    return !d || advance(d, s0, F0, F1, F2, s_end);
}

/* A long rest of the step (more than LONG_SAMPLES sample intervals; plate_contact.c's
 * next_event_long): the bound of the exact solution (la_quiet, linalg.h) proves stretches
 * free of events, crossed in one exact step each; where it cannot (a transient, an approaching
 * zero, a lifted wheel: the wheelset then rolls freely) the scan samples at h_sample, for at
 * most LONG_SAMPLES intervals, then the rest at (rest) / LONG_SAMPLES: the cost of a step is
 * bounded whatever its length. */
#define LONG_SAMPLES 4096
static int next_event_long(ModelData *data, int idx, const WheelsetContactSet *st,
                           const double sigma[2], const double s0[4], const double F0[2],
                           const double F1[2], const double F2[2], const double r0[2],
                           const double dr[2], const double ddr[2], double L, int first,
                           const WheelsetDiscretisation *d_dt, long *work, double *x_ev,
                           double s_ev[4], int *who, double s_end[4]) {
    const WheelsetModel *m = &data->m;
    const double tol = data->tol, kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    double K[2][2], B[2][2], Minv[2][2] = {{m->Minv[0], 0.0}, {0.0, m->Minv[1]}};
    double e[2], f[2], lq[2][2], lv[2][2];
    set_KB(m, idx, K, B);
    for (int w = 0; w < 2; w++) {   /* wheel_N: N0 + kc r + bc dr - kc Wc.q - bc Wc.qd */
        e[w] = m->N0[w] + kc * r0[w] + bc * dr[w];
        f[w] = kc * dr[w];
        for (int a = 0; a < 2; a++) {
            lq[w][a] = -kc * m->Wc[a][w];
            lv[w][a] = -bc * m->Wc[a][w];
        }
    }
    LaQuiet qb;
    /* the bound is for a force and rails linear in x: a quadratic rail samples instead */
    const int quadratic = F2[0] != 0.0 || F2[1] != 0.0 || ddr[0] != 0.0 || ddr[1] != 0.0;
    const int bounded = !quadratic &&
                        la_quiet_init(&qb, 2, &Minv[0][0], &K[0][0], &B[0][0], F0, F1, 2, e, f,
                                      &lq[0][0], &lv[0][0], sigma);
    double hs = st->h_sample;
    const WheelsetDiscretisation *d_hs;
    WheelsetDiscretisation own;
    if (first) d_hs = set_disc(data, idx, hs, d_dt, work);
    else d_hs = counted_A(m, st->A, hs, &own, work) ? NULL : &own;
    if (!d_hs) return -1;
    double sa[4], sb[4], Na[2], ga[2], Nb[2], gb[2], last_ok[2], roots[2];
    memcpy(sa, s0, sizeof sa);
    signed_N(m, st, sigma, sa, r0, dr, ddr, F0, F1, F2, 0.0, Na, ga);
    for (int w = 0; w < 2; w++) last_ok[w] = Na[w] >= 0 ? 0.0 : -1.0;
    Memo memo;
    memo.n = memo.next = 0;
    Run run = {m, st, s0, F0, F1, F2, r0, dr, ddr, 0, 0, 0, 1.0, work, &memo};
    double a = 0.0;
    for (int n = 0; a < L; n++) {
        if (n == LONG_SAMPLES) {   /* the bound did not tell for long: coarser from here */
            hs = fmax(hs, (L - a) / LONG_SAMPLES);
            if (counted_A(m, st->A, hs, &own, work)) return -1;
            d_hs = &own;
        }
        const double J = bounded ? la_quiet_length(&qb, sa, a) : 0.0;
        const int jump = J >= 2 * hs;
        const double bnd = jump ? (J >= L - a ? L : a + J) : (hs >= L - a ? L : a + hs);
        if (jump && bnd == L) break;   /* no event up to L */
        const double len = bnd - a;
        WheelsetDiscretisation fresh;
        const WheelsetDiscretisation *d = d_hs;
        if (len != hs) {
            if (counted_A(m, st->A, len, &fresh, work)) return -1;
            d = &fresh;
        }
        double Fa[2], Fa1[2];
        force_at(F0, F1, F2, a, Fa, Fa1);
        if (++*work > MAX_WORK) return -2;
        if (advance(d, sa, Fa, Fa1, F2, sb)) return -1;
        signed_N(m, st, sigma, sb, r0, dr, ddr, F0, F1, F2, bnd, Nb, gb);
        if (!jump) {   /* the scan's test, as a short step's */
            int r = interval_roots(&run, sigma, tol, a, bnd, Na, ga, Nb, gb, last_ok, roots);
            if (r < 0) return -1;
            if (r > 0) return take_event(&run, roots, x_ev, s_ev, who);
        }
        for (int w = 0; w < 2; w++) {
            if (Nb[w] >= 0) last_ok[w] = bnd;
            Na[w] = Nb[w];
            ga[w] = gb[w];
        }
        memcpy(sa, sb, sizeof sa);
        a = bnd;
    }
    return rest_in_one(data, idx, st, s0, F0, F1, F2, L, first, d_dt, work, s_end) ? -1 : 0;
}

/* The first event of set idx from s0 within [0, L] (plate_contact.c's next_event): its time
 * x_ev, the state there, the wheels switching (who bits); 0 none (s_end the state at L), 1
 * found, -1 failure, -2 the step's work (*work) past MAX_WORK. F0, F1: the set's force; r0,
 * dr: the rails from s0 on. */
static int next_event(ModelData *data, int idx, const int closed[2], const double s0[4],
                      const double F0[2], const double F1[2], const double F2[2],
                      const double r0[2], const double dr[2], const double ddr[2], double L,
                      int first, const WheelsetDiscretisation *d_dt, long *work, double *x_ev,
                      double s_ev[4], int *who, double s_end[4]) {
    const WheelsetModel *m = &data->m;
    const WheelsetContactSet *st = get_set(data, idx);
    const double tol = data->tol;
    double sigma[2];
    for (int w = 0; w < 2; w++) sigma[w] = closed[w] ? 1.0 : -1.0;
    int nsub = 1;
    if (isfinite(st->h_sample)) {
        double q = ceil(L / st->h_sample);
        if (q > LONG_SAMPLES)
            return next_event_long(data, idx, st, sigma, s0, F0, F1, F2, r0, dr, ddr, L, first,
                                   d_dt, work, x_ev, s_ev, who, s_end);
        nsub = q > 1 ? (int)q : 1;
    }
    const double hs = L / nsub;
    double sa[4], sb[4], Na[2], ga[2], Nb[2], gb[2], last_ok[2], roots[2];
    memcpy(sa, s0, sizeof sa);
    signed_N(m, st, sigma, sa, r0, dr, ddr, F0, F1, F2, 0.0, Na, ga);
    for (int w = 0; w < 2; w++) last_ok[w] = Na[w] >= 0 ? 0.0 : -1.0;
    Memo memo;
    memo.n = memo.next = 0;
    Run run = {m, st, s0, F0, F1, F2, r0, dr, ddr, 0, 0, 0, 1.0, work, &memo};
    /* one length hs (the cache holds hs and dt); after an event one exponential, once */
    const double len = nsub == 1 ? L : hs;
    const WheelsetDiscretisation *d;
    WheelsetDiscretisation fresh;
    if (first) d = set_disc(data, idx, len, d_dt, work);
    else d = counted_A(m, st->A, len, &fresh, work) ? NULL : &fresh;
    if (!d) return -1;
    double a = 0.0;
    for (int i = 0; i < nsub; i++) {
        const double b = i == nsub - 1 ? L : (i + 1) * hs;
        /* the interval from sa: its force at a */
        double Fa[2], Fa1[2];
        force_at(F0, F1, F2, i == 0 ? 0.0 : a, Fa, Fa1);
        if (++*work > MAX_WORK) return -2;
        if (advance(d, sa, Fa, Fa1, F2, sb)) return -1;
        signed_N(m, st, sigma, sb, r0, dr, ddr, F0, F1, F2, b, Nb, gb);
        int r = interval_roots(&run, sigma, tol, a, b, Na, ga, Nb, gb, last_ok, roots);
        if (r < 0) return -1;
        if (r > 0) return take_event(&run, roots, x_ev, s_ev, who);
        for (int w = 0; w < 2; w++) {
            if (Nb[w] >= 0) last_ok[w] = b;
            Na[w] = Nb[w];
            ga[w] = gb[w];
        }
        memcpy(sa, sb, sizeof sa);
        a = b;
    }
    /* no event: the whole rest in one exact step (the linear step itself in the closed set) */
    if (nsub == 1) {
        memcpy(s_end, sb, sizeof sb);
        return 0;
    }
    return rest_in_one(data, idx, st, s0, F0, F1, F2, L, first, d_dt, work, s_end) ? -1 : 0;
}

/* the events of one step, logged once the step has succeeded */
#define EVENT_LOG_MAX 64
typedef struct {
    int n, dropped;
    double t[EVENT_LOG_MAX];
    int wheel[EVENT_LOG_MAX], closing[EVENT_LOG_MAX];
} EventBuffer;

static void toggle(WheelsetContact *c, int w, double t, EventBuffer *b) {
    c->closed[w] = !c->closed[w];
    if (!c->closed[w]) c->n_liftoff[w] += 1.0;
    if (!b) return;
    if (b->n == EVENT_LOG_MAX) { b->dropped++; return; }
    b->t[b->n] = t;
    b->wheel[b->n] = w;
    b->closing[b->n] = c->closed[w];
    b->n++;
}

static const char *const WHEEL_NAME[2] = {"L", "R"};

static void log_events(ModelInstance *comp, const EventBuffer *b) {
    for (int i = 0; i < b->n; i++)
        logMessage(comp, OK, LOG_EVENTS, "contact event at t = %.17g s: wheel %s %s", b->t[i],
                   WHEEL_NAME[b->wheel[i]], b->closing[i] ? "closes (lands)" : "opens (lifts off)");
    if (b->dropped)
        logMessage(comp, OK, LOG_EVENTS, "... and %d more contact events in this step", b->dropped);
}

/* the rails of the current time act: the damper-jump rule with pulling jumps clipped (s in
 * place), then each wheel's state by the sign of N_w beyond the gate */
static void contact_apply(ModelData *data, WheelsetContact *c, double s[4], const Inputs *u,
                          double t, EventBuffer *b) {
    double he[2], sp[4];
    for (int w = 0; w < 2; w++) he[w] = u->r[w] - data->r_end[w] < 0 ? u->r[w] : data->r_end[w];
    post_jump(&data->m, s, he, u->r, sp);
    memcpy(s, sp, sizeof sp);
    for (int w = 0; w < 2; w++) {
        const double N = wheel_N(&data->m, s, u->r, u->dr, w);
        if ((c->closed[w] && N < -data->tol) || (!c->closed[w] && N > data->tol))
            toggle(c, w, t, b);
    }
}

static void unilateral_initialize(ModelInstance *comp, const Inputs *u) {
    WheelsetContact *c = &D->contact;
    memset(c, 0, sizeof *c);
    /* from the state before any jump at t0 (plate3dof.unilateral): inputs that differ at t0
     * switch at the first communication point (CS) or in the initial event iteration (ME) */
    const double zero[2] = {0.0, 0.0};
    const bool ramp = V[vr_start_on_inputs] != 0.0;
    for (int w = 0; w < 2; w++)
        c->closed[w] = wheel_N(&D->m, D->s, D->r_end, ramp ? u->dr : zero, w) >= 0;
}

static void unilateral_outputs(ModelInstance *comp, const Inputs *u) {
    WheelsetContact c = D->contact;
    double s[4];
    memcpy(s, D->s, sizeof s);
    /* force coupling, co-simulation: the state just after the rails of this time acted, the
     * contacts switched too; motion coupling: the state before any jump */
    if (comp->type == CoSimulation && !WHEELSET_MOTION)
        contact_apply(D, &c, s, u, comp->st.time, NULL);
    outputs(comp, s, u, c.closed);
}

/* one step through every event; F0 + F1 tau + F2 tau^2 / 2 the linear model's force over the
 * step */
static Status unilateral_do_step(ModelInstance *comp, const WheelsetDiscretisation *d, double dt,
                                 const Inputs *u, const double F0[2], const double F1[2],
                                 const double F2[2], char *failure, size_t len) {
    WheelsetContact c = D->contact;
    EventBuffer events;   /* only n entries are read */
    events.n = events.dropped = 0;
    const double t = comp->st.time;
    double sc[4], tau = 0.0;
    memcpy(sc, D->s, sizeof sc);
    contact_apply(D, &c, sc, u, t, &events);
    int n_events = 0, over = 0;
    long work = 0;
    for (;;) {
        const int idx = set_index(c.closed), first = tau == 0.0;
        if (!first && !(dt - tau > 0)) break;   /* an event at the step's end */
        double Fs0[2], Fs1[2], Fs2[2], r0[2], dr0[2], x_ev = 0.0, s_ev[4], s_end[4];
        int who = 0;
        force_at(F0, F1, F2, first ? 0.0 : tau, Fs0, Fs1);
        for (int w = 0; w < 2; w++) {
            Fs2[w] = F2[w];
            r0[w] = first ? u->r[w] : (u->r[w] + u->dr[w] * tau) + 0.5 * u->ddr[w] * (tau * tau);
            dr0[w] = first ? u->dr[w] : u->dr[w] + u->ddr[w] * tau;
        }
        set_forces(&D->m, c.closed, r0, dr0, Fs0, Fs1);
        set_forces_quadratic(&D->m, c.closed, u->ddr, Fs1, Fs2);
        const int r = next_event(D, idx, c.closed, sc, Fs0, Fs1, Fs2, r0, dr0, u->ddr, dt - tau,
                                 first, d, &work, &x_ev, s_ev, &who, s_end);
        if (r == -2) { over = 1; break; }
        if (r < 0) {
            snprintf(failure, len, "the matrix exponential or the state overflowed inside the "
                     "step [%.17g, %.17g] s (the wheelset's parameters are too extreme)", t,
                     t + dt);
            return Error;
        }
        if (r == 0) {
            for (int w = 0; w < 2; w++)
                if (!c.closed[w]) c.t_flight[w] += dt - tau;
            memcpy(sc, s_end, sizeof sc);
            break;
        }
        for (int w = 0; w < 2; w++)
            if (!c.closed[w]) c.t_flight[w] += x_ev;
        tau += x_ev;
        memcpy(sc, s_ev, sizeof sc);
        for (int w = 0; w < 2; w++)
            if (who & (1 << w)) {
                toggle(&c, w, t + tau, &events);
                n_events++;
            }
        if (n_events > MAX_EVENTS) {
            snprintf(failure, len, "more than %d contact events inside the step [%.17g, %.17g] s: "
                     "a chattering contact (the Zeno rule of plate3dof.unilateral)", MAX_EVENTS,
                     t, t + dt);
            return Error;
        }
        if (work > MAX_WORK) { over = 1; break; }   /* the events' searches (Brent) since */
    }
    if (over) {
        snprintf(failure, len, "the event search inside the step [%.17g, %.17g] s ran past its "
                 "work budget (%ld matrix exponentials) after %d contact events: a chattering "
                 "contact (the Zeno rule of plate3dof.unilateral, bounded in work)", t, t + dt,
                 MAX_WORK / WORK_EXP, n_events);
        return Error;
    }
    double r_new[2];
    bool finite = true;
    for (int i = 0; i < 4; i++) finite &= isfinite(sc[i]) != 0;
    for (int w = 0; w < 2; w++) {
        r_new[w] = (u->r[w] + u->dr[w] * dt) + 0.5 * u->ddr[w] * (dt * dt);
        finite &= isfinite(r_new[w]) != 0;
    }
    if (!finite) {
        snprintf(failure, len, "the new state would not be finite (overflow)");
        return Error;
    }
    memcpy(D->s, sc, sizeof sc);
    memcpy(D->r_end, r_new, sizeof r_new);
    D->contact = c;
    log_events(comp, &events);
    return OK;
}

/* a restored FMU state: the contact flags 0 or 1, the counters finite, the set caches in range */
static bool check_contact(const ModelData *d, char *why, size_t len) {
    for (int w = 0; w < 2; w++)
        if (d->contact.closed[w] != 0 && d->contact.closed[w] != 1) {
            snprintf(why, len, "contact flag of wheel %s is %d, neither 0 nor 1", WHEEL_NAME[w],
                     d->contact.closed[w]);
            return false;
        }
    if (!check_finite(d->contact.n_liftoff, 2, "n_liftoff", why, len) ||
        !check_finite(d->contact.t_flight, 2, "t_flight", why, len) ||
        !check_finite(d->contact.t_open, 2, "t_open", why, len) ||
        !check_finite(&d->tol, 1, "tol", why, len))
        return false;
    for (int i = 0; i < WS_SETS; i++)
        if (!check_step_cache(d->sets[i].nDisc, d->sets[i].nextDisc, WS_DISC_SLOTS,
                              &d->sets[i].disc[0].dt, sizeof d->sets[i].disc[0], why, len))
            return false;
    return true;
}

/* ---- model exchange events --------------------------------------------------------------- */

void model_get_event_indicators(ModelInstance *comp, double z[]) {
    const Inputs u = inputs(comp);
    for (int w = 0; w < 2; w++) z[w] = unilateral(comp) ? wheel_N(&D->m, D->s, u.r, u.dr, w) : 1.0;
}

bool model_update_discrete_states(ModelInstance *comp) {
    if (!unilateral(comp)) return false;
    const Inputs u = inputs(comp);
    WheelsetContact *c = &D->contact;
    const double band = 1e-12 * fmax(fabs(D->m.N0[0]), fabs(D->m.N0[1]));
    const WheelsetContactSet *st = get_set(D, set_index(c->closed));
    double F0[2], F1[2];
    forces(&D->m, &u, F0, F1);
    set_forces(&D->m, c->closed, u.r, u.dr, F0, F1);
    double N[2], dN[2];
    for (int w = 0; w < 2; w++) {
        N[w] = wheel_N(&D->m, D->s, u.r, u.dr, w);
        dN[w] = wheel_dN(&D->m, st, D->s, F0, u.dr, NULL, w);
    }
    bool changed = false;
    for (int w = 0; w < 2; w++) {
        /* the sign of N_w decides; at the zero itself (a host's root finder hands the state
         * with N_w = 0 or a rounding short of it) the direction N_w moves in decides */
        const bool open = c->closed[w] && (N[w] < -band || (N[w] <= band && dN[w] < 0));
        const bool close = !c->closed[w] && (N[w] > band || (N[w] >= -band && dN[w] > 0));
        if (!open && !close) continue;
        c->closed[w] = close;
        if (open) {
            c->n_liftoff[w] += 1.0;
            c->t_open[w] = comp->st.time;
        } else {
            c->t_flight[w] += comp->st.time - c->t_open[w];
        }
        changed = true;
        logMessage(comp, OK, LOG_EVENTS, "contact event at t = %.17g s: wheel %s %s",
                   comp->st.time, WHEEL_NAME[w], close ? "closes (lands)" : "opens (lifts off)");
    }
    return changed;
}

/* ---- the model hooks of model.h ---------------------------------------------------------- */

static void clear_hold(ModelInstance *comp) {
    D->held = 0;
    D->dt_held = 0.0;
    memset(D->dr_end, 0, sizeof D->dr_end);
#if WHEELSET_MOTION
    memset(D->dw_last, 0, sizeof D->dw_last);
    memset(D->a_w, 0, sizeof D->a_w);
    D->have_dw_last = 0;
#endif
}

void model_reset(ModelInstance *comp) {
    clear_hold(comp);
    memset(D->s, 0, sizeof D->s);
    memset(D->r_end, 0, sizeof D->r_end);
#if WHEELSET_MOTION
    memset(D->w_end, 0, sizeof D->w_end);
    D->restart = 0;
#endif
    D->nDisc = D->nextDisc = 0;
    memset(&D->contact, 0, sizeof D->contact);
    for (int i = 0; i < WS_SETS; i++) D->sets[i].valid = 0;
}

bool model_parameters(ModelInstance *comp, char *failure, size_t len) {
    double p[N_PAR];
    for (int i = 0; i < N_PAR; i++) p[i] = V[PAR_VR[i]];
    D->nDisc = D->nextDisc = 0;   /* every cached exponential belongs to the old parameters */
    if (!build(&D->m, p, failure, len)) {
        V[vr_N0_L] = V[vr_N0_R] = NAN;
        return false;
    }
    V[vr_N0_L] = D->m.N0[0];
    V[vr_N0_R] = D->m.N0[1];
    D->tol = ZENO_TOL * fmax(fabs(D->m.N0[0]), fabs(D->m.N0[1]));
    for (int i = 0; i < WS_SETS; i++) D->sets[i].valid = 0;   /* they belong to the old ones */
    return true;
}

void model_initialize(ModelInstance *comp) {
    const Inputs u = inputs(comp);
    clear_hold(comp);
    memset(D->s, 0, sizeof D->s);
    memset(D->r_end, 0, sizeof D->r_end);
#if WHEELSET_MOTION
    memset(D->w_end, 0, sizeof D->w_end);
    /* w is the plate's state: a master that hands the loop's start values around a fixed
     * number of times (libcosim: once per component, then once more after leaving
     * initialization) sets a w at t0 that differs from the one initialized on; the start
     * then follows the inputs present at the first doStep (model_do_step) */
    D->restart = V[vr_start_on_inputs] != 0.0;
#endif
    unilateral_initialize(comp, &u);
    if (V[vr_start_on_inputs] == 0.0) return;   /* at rest in the static equilibrium */
    /* riding the initial ramp r + dr t under Q (plate3dof.linear_system.LinearSystem.on_ramp):
     * q = q0 + qd t with K qd = F1, K q0 + B qd = F0; at rest in equilibrium when dr = 0. At
     * rest on moving rails the stiff contacts would kick the wheelset at t0. No jump. */
    double F0[2], F1[2], qd[2];
    forces(&D->m, &u, F0, F1);
    LaMat A, B;
    for (int pass = 0; pass < 2; pass++) {
        for (int i = 0; i < 2; i++) {
            for (int j = 0; j < 2; j++) A[i][j] = D->m.K[i][j];
            B[i][0] = pass == 0 ? F1[i] : F0[i] - (D->m.B[i][0] * qd[0] + D->m.B[i][1] * qd[1]);
        }
        la_lu_solve(2, A, 1, B);
        for (int i = 0; i < 2; i++) {
            if (pass == 0) qd[i] = B[i][0];
            else D->s[i] = B[i][0];
        }
    }
    D->s[2] = qd[0];
    D->s[3] = qd[1];
    memcpy(D->r_end, u.r, sizeof D->r_end);
#if WHEELSET_MOTION
    memcpy(D->w_end, u.w, sizeof D->w_end);
#endif
    unilateral_initialize(comp, &u);
}

void model_outputs(ModelInstance *comp) {
    const Inputs u = output_inputs(comp);
    double s[4];
    if (unilateral(comp)) {
        unilateral_outputs(comp, &u);
        return;
    }
    if (comp->type == CoSimulation && !WHEELSET_MOTION) post_jump(&D->m, D->s, D->r_end, u.r, s);
    else memcpy(s, D->s, sizeof s);   /* motion: the state before any jump */
    outputs(comp, s, &u, NULL);
}

void model_invalid_outputs(ModelInstance *comp) {
    for (int i = 0; i < N_OUT; i++) V[OUT_VR[i]] = NAN;
    V[vr_contact_lost] = 0.0;
    for (int w = 0; w < 2; w++) {
        V[vr_contact_L + w] = 0.0;
        V[vr_F_L + w] = V[vr_n_liftoff_L + w] = V[vr_t_flight_L + w] = V[vr_zN_L + w] = NAN;
    }
}

/* the augmented system (s, F, F1, F2): sd = A s + [0; M^-1] F, dF/dt = F1, dF1/dt = F2,
 * dF2/dt = 0 (F = F0 + F1 tau + F2 tau^2 / 2) */
static int discretise_A(const WheelsetModel *m, const double A[4][4], double dt,
                        WheelsetDiscretisation *d, int *squarings) {
    LaMat Z, E;
    memset(Z, 0, sizeof Z);
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) Z[i][j] = A[i][j] * dt;
    for (int i = 0; i < 2; i++) {
        Z[2 + i][4 + i] = m->Minv[i] * dt;
        Z[4 + i][6 + i] = dt;
        Z[6 + i][8 + i] = dt;
    }
    const int sq = la_expm(10, Z, E);
    if (squarings) *squarings = sq;
    d->dt = dt;
    for (int i = 0; i < 4; i++) {
        for (int j = 0; j < 4; j++) d->Phi[i][j] = E[i][j];
        for (int j = 0; j < 2; j++) {
            d->Gamma0[i][j] = E[i][4 + j];
            d->Gamma1[i][j] = E[i][6 + j];
            d->Gamma2[i][j] = E[i][8 + j];
        }
    }
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 10; j++)
            if (!isfinite(E[i][j])) return 1;
    return 0;
}

static int discretise(const WheelsetModel *m, double dt, WheelsetDiscretisation *d) {
    return discretise_A(m, m->A, dt, d, NULL);
}

/* after a successful step with inputs u over dt: the outputs take the inputs at the end of
 * their hold until the host sets one (issue 27); the motion form's a_w from the last two dw */
static void hold_after_step(ModelInstance *comp, const Inputs *u, double dt) {
    D->held = 1;
    D->dt_held = dt;
    for (int w = 0; w < 2; w++) D->dr_end[w] = u->dr[w] + u->ddr[w] * dt;
#if WHEELSET_MOTION
    for (int w = 0; w < 2; w++) {
        D->a_w[w] = D->have_dw_last ? (u->dw[w] - D->dw_last[w]) / dt : 0.0;
        if (!isfinite(D->a_w[w])) D->a_w[w] = 0.0;
        D->dw_last[w] = u->dw[w];
    }
    D->have_dw_last = 1;
#endif
}

void model_inputs_set(ModelInstance *comp) { D->held = 0; }

/* the inputs the outputs use: as set, or while held (co-simulation, after a step and before
 * the host sets an input) those at the end of the step's hold */
static Inputs output_inputs(const ModelInstance *comp) {
    Inputs u = inputs(comp);
    const ModelData *data = &comp->st.data;
    if (comp->type != CoSimulation || !data->held) return u;
#if WHEELSET_MOTION
    const double dt = data->dt_held;
#endif
    for (int w = 0; w < 2; w++) {
        u.r[w] = data->r_end[w];   /* r + dr dt + ddr dt^2 / 2: no jump */
        u.dr[w] = data->dr_end[w];
#if WHEELSET_MOTION
        u.w[w] = (u.w[w] + u.dw[w] * dt) + 0.5 * data->a_w[w] * (dt * dt);
        u.dw[w] = u.dw[w] + data->a_w[w] * dt;
#endif
    }
    return u;
}

Status model_do_step(ModelInstance *comp, double dt, char *failure, size_t len) {
    const WheelsetDiscretisation *d = NULL;
    for (int i = 0; i < D->nDisc; i++)
        if (D->disc[i].dt == dt) { d = &D->disc[i]; break; }
    if (!d) {   /* computed aside: a failed exponential must not replace a cached one */
        WheelsetDiscretisation fresh;
        if (discretise(&D->m, dt, &fresh) != 0) {
            snprintf(failure, len, "the matrix exponential for step size %.17g overflows in "
                     "double precision (the wheelset's parameters are too extreme for it)", dt);
            return Error;
        }
        WheelsetDiscretisation *slot = &D->disc[D->nextDisc];
        *slot = fresh;
        D->nextDisc = (D->nextDisc + 1) % N_DISCRETISATIONS;
        if (D->nDisc < N_DISCRETISATIONS) D->nDisc++;
        d = slot;
    }
#if WHEELSET_MOTION
    ModelData before;   /* a refused first step leaves the instance as it was */
    const bool restarted = D->restart != 0;
    if (restarted) {   /* the start on the inputs at t0 as they are now (same inputs: same state) */
        before = *D;
        model_initialize(comp);
        D->restart = 0;
    }
#endif
    const Inputs u = inputs(comp);
    double sp[4], F0[2], F1[2], F2[2], s_new[4], r_new[2];
#if WHEELSET_MOTION
    /* w ramps from where it ended to w + dw dt: no jump, the rate the secant's */
    double w_new[2], rate[2];
    for (int j = 0; j < 2; j++) {
        w_new[j] = u.w[j] + u.dw[j] * dt;
        rate[j] = (w_new[j] - D->w_end[j]) / dt;
    }
    forces_motion(&D->m, D->w_end, rate, u.r, u.dr, F0, F1);
#else
    forces(&D->m, &u, F0, F1);
#endif
    rail_quadratic(&D->m, u.ddr, NULL, F1, F2);
    if (unilateral(comp)) {
        Status st = unilateral_do_step(comp, d, dt, &u, F0, F1, F2, failure, len);
#if WHEELSET_MOTION
        if (st == OK) memcpy(D->w_end, w_new, sizeof w_new);
        else if (restarted) *D = before;
#endif
        if (st == OK) hold_after_step(comp, &u, dt);
        return st;
    }
    post_jump(&D->m, D->s, D->r_end, u.r, sp);
    bool finite = true;
    for (int i = 0; i < 4; i++) {
        double a = 0.0, b = 0.0, c = 0.0, e = 0.0;
        for (int k = 0; k < 4; k++) a += d->Phi[i][k] * sp[k];
        for (int k = 0; k < 2; k++) b += d->Gamma0[i][k] * F0[k];
        for (int k = 0; k < 2; k++) c += d->Gamma1[i][k] * F1[k];
        for (int k = 0; k < 2; k++) e += d->Gamma2[i][k] * F2[k];
        s_new[i] = ((a + b) + c) + e;
        if (fabs(s_new[i]) < STATE_FLUSH) s_new[i] = 0.0;   /* no slow subnormal arithmetic */
        finite &= isfinite(s_new[i]) != 0;
    }
    for (int w = 0; w < 2; w++) {
        r_new[w] = (u.r[w] + u.dr[w] * dt) + 0.5 * u.ddr[w] * (dt * dt);
        finite &= isfinite(r_new[w]) != 0;
#if WHEELSET_MOTION
        finite &= isfinite(w_new[w]) != 0;
#endif
    }
    if (!finite) {   /* s, r_end untouched */
#if WHEELSET_MOTION
        if (restarted) *D = before;
#endif
        snprintf(failure, len, "the new state would not be finite (overflow)");
        return Error;
    }
    memcpy(D->s, s_new, sizeof s_new);
    memcpy(D->r_end, r_new, sizeof r_new);
#if WHEELSET_MOTION
    memcpy(D->w_end, w_new, sizeof w_new);
#endif
    hold_after_step(comp, &u, dt);
    return OK;
}

/* A saved state handed back by the host: the cache counters in range, the cached step sizes
 * valid, the state and the hold ends finite (the parameter-derived fields are rebuilt). */
bool model_check_data(const ModelData *d, char *why, size_t len);
bool model_check_data(const ModelData *d, char *why, size_t len) {
    return check_step_cache(d->nDisc, d->nextDisc, N_DISCRETISATIONS, &d->disc[0].dt,
                            sizeof d->disc[0], why, len) &&
           check_finite(d->s, 4, "wheelset state", why, len) &&
           check_finite(d->r_end, 2, "r_end", why, len) &&
           check_finite(d->dr_end, 2, "dr_end", why, len) &&
           check_finite(&d->dt_held, 1, "dt_held", why, len) &&
           (d->held == 0 || d->held == 1 || (snprintf(why, len, "held flag %d is neither 0 nor "
               "1", d->held), false)) &&
           check_contact(d, why, len)
#if WHEELSET_MOTION
           && check_finite(d->w_end, 2, "w_end", why, len)
           && check_finite(d->dw_last, 2, "dw_last", why, len)
           && check_finite(d->a_w, 2, "a_w", why, len)
           && (d->have_dw_last == 0 || d->have_dw_last == 1 || (snprintf(why, len, "dw_last flag "
               "%d is neither 0 nor 1", d->have_dw_last), false))
           && (d->restart == 0 || d->restart == 1 || (snprintf(why, len, "restart flag %d "
               "is neither 0 nor 1", d->restart), false))
#endif
        ;
}

void model_get_states(const ModelInstance *comp, double x[]) {
    memcpy(x, comp->st.data.s, 4 * sizeof(double));
}

void model_set_states(ModelInstance *comp, const double x[]) {
    memcpy(D->s, x, sizeof D->s);
}

void model_get_derivatives(ModelInstance *comp, double dx[]) {
    const Inputs u = inputs(comp);
    if (unilateral(comp)) set_derivatives(comp, D->contact.closed, D->s, &u, dx);
    else derivatives(&D->m, D->s, &u, dx);
}

static int index_of(const unsigned *vrs, int n, ValueReference vr) {
    for (int i = 0; i < n; i++)
        if (vrs[i] == vr) return i;
    return -1;
}

/* unilateral co-simulation: a pulling rail jump (r_w < r_end_w) transmits no damper impulse
 * (contact_apply), so on its side the jump rule's derivative is 0 (issue 33 finding 9; at
 * r_w = r_end_w the pushing side's, as contact_apply's rule) */
#if !WHEELSET_MOTION
static bool pulling(const ModelInstance *comp, int w) {
    const ModelData *d = &comp->st.data;
    return unilateral(comp) && comp->st.values[IN_VR[IN_r_L + w]] - d->r_end[w] < 0;
}
#endif

/* the contact set the outputs use now (unilateral_outputs): force coupling, co-simulation,
 * the set switched by the rails of the current time (a rail set since the last step can open
 * or close a wheel before any step); otherwise the stored one. Its derivatives are the side
 * of the law this set is on (issue 33 finding 9: a wheel opened by a rail showed N_w's). */
static void output_set(const ModelInstance *comp, int closed[2]) {
    ModelData *data = (ModelData *)&comp->st.data;   /* contact_apply reads it only */
    WheelsetContact c = data->contact;
    if (unilateral(comp) && comp->type == CoSimulation && !WHEELSET_MOTION) {
        double s[4];
        memcpy(s, data->s, sizeof s);
        const Inputs u = inputs(comp);
        contact_apply(data, &c, s, &u, comp->st.time, NULL);
    }
    closed[0] = c.closed[0];
    closed[1] = c.closed[1];
}

/* the accelerations' partials in the contact set of a lifted wheel (closed: output_set's):
 * the set's A for the states; a lifted wheel's rail acts no more (co-simulation: but through
 * a pushing jump's impulse, the one-sided derivative of the jump rule); the axle-box inputs
 * as linear */
static bool lifted_acc_partial(const ModelInstance *comp, const int closed[2], int r,
                               ValueReference known, double *value) {
    const ModelData *data = &comp->st.data;
    const WheelsetModel *m = &data->m;
    const WheelsetContactSet *st = get_set((ModelData *)data, set_index(closed));
    const int i = OUT_ddz + r, j = index_of(IN_VR, N_IN, known);
    if (j >= 0) {
#if WHEELSET_MOTION
        if (j >= IN_dr_L) *value = closed[j - IN_dr_L] ? m->Ddr[i][j - IN_dr_L] : 0.0;
        else if (j >= IN_dw_L) *value = m->Ddw[i][j - IN_dw_L];
        else if (j >= IN_r_L)
            *value = closed[j - IN_r_L] ? m->Dr[i][j - IN_r_L] : 0.0;
        else *value = m->Dw[i][j - IN_w_L];
#else
        if (j >= IN_dr_L) {
            *value = closed[j - IN_dr_L] ? m->Ddr[i][j - IN_dr_L] : 0.0;
        } else if (j >= IN_r_L) {
            const int w = j - IN_r_L;
            double v = closed[w] ? m->Dr[i][w] : 0.0;
            if (comp->type == CoSimulation && !pulling(comp, w))
                for (int c = 0; c < 4; c++) v += st->A[2 + r][c] * m->Bj[c][w];
            *value = v;
        } else {
            *value = m->DQ[i][j - IN_Q_L];
        }
#endif
        return true;
    }
    const int k = index_of(STATE_VR, N_STATES, known);
    if (k >= 0 && comp->type == ModelExchange) {
        *value = st->A[2 + r][k];
        return true;
    }
    return false;
}

/* d F0 / d u_j, d F1 / d u_j of forces(): the generalised force and its rate per unit input */
static void unit_forces(const WheelsetModel *m, int j, double dF0[2], double dF1[2]) {
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    for (int a = 0; a < 2; a++) {
        dF0[a] = dF1[a] = 0.0;
        if (j >= IN_dr_L && j < IN_dr_L + 2) {
            dF0[a] = m->Wc[a][j - IN_dr_L] * bc;
            dF1[a] = m->Wc[a][j - IN_dr_L] * kc;
        } else if (j >= IN_r_L && j < IN_r_L + 2) {
            dF0[a] = m->Wc[a][j - IN_r_L] * kc;
#if WHEELSET_MOTION
        } else if (j >= IN_dw_L && j < IN_dw_L + 2) {
            dF0[a] = m->Hq[a][j - IN_dw_L] * m->p[PAR_b_L + j - IN_dw_L];
            dF1[a] = m->Hq[a][j - IN_dw_L] * m->p[PAR_k_L + j - IN_dw_L];
        } else {
            dF0[a] = m->Hq[a][j - IN_w_L] * m->p[PAR_k_L + j - IN_w_L];
#else
        } else {
            dF0[a] = -m->Hq[a][j - IN_Q_L];
#endif
        }
    }
}

/* the direct term of input j in output i's row */
static double direct_term(const WheelsetModel *m, int i, int j) {
#if WHEELSET_MOTION   /* the inputs in the order w, r, dw, dr */
    if (j >= IN_dr_L) return m->Ddr[i][j - IN_dr_L];
    if (j >= IN_dw_L) return m->Ddw[i][j - IN_dw_L];
    if (j >= IN_r_L) return m->Dr[i][j - IN_r_L];
    return m->Dw[i][j - IN_w_L];
#else
    if (j >= IN_dr_L) return m->Ddr[i][j - IN_dr_L];
    if (j >= IN_r_L) return m->Dr[i][j - IN_r_L];
    return m->DQ[i][j - IN_Q_L];
#endif
}

/* Initialization mode with start_on_inputs (issue 33 finding 8): the initial state rides the
 * ramp of the inputs (model_initialize: K qd = F1, K q0 + B qd = F0, linear in every input),
 * with no jump at t0 (r_end follows r): d y / d u_j = C s_ramp(e_j) + the direct term. In the
 * contact set the outputs use (a lifted wheel: unilateral), the accelerations are the set's
 * (its A on s_ramp, M^-1 times the force of the wheels on the rail) and F_w is N_w's while on
 * the rail, 0 lifted. */
static bool init_ramp_partial(const ModelInstance *comp, int i, int force_w, int j,
                              double *value) {
    ModelData *data = (ModelData *)&comp->st.data;   /* get_set fills the set cache only */
    const WheelsetModel *m = &data->m;
    double dF0[2], dF1[2], S[4] = {0, 0, 0, 0};
    unit_forces(m, j, dF0, dF1);
    LaMat A, B;
    for (int pass = 0; pass < 2; pass++) {   /* model_initialize's two solves */
        for (int a = 0; a < 2; a++) {
            for (int b = 0; b < 2; b++) A[a][b] = m->K[a][b];
            B[a][0] = pass == 0 ? dF1[a] : dF0[a] - (m->B[a][0] * S[2] + m->B[a][1] * S[3]);
        }
        la_lu_solve(2, A, 1, B);
        for (int a = 0; a < 2; a++) S[pass == 0 ? 2 + a : a] = B[a][0];
    }
    const bool uni = unilateral(comp);
    int closed[2];
    output_set(comp, closed);
    const bool on[2] = {!uni || closed[0], !uni || closed[1]};
    if (force_w >= 0) i = OUT_N_L + force_w;
    double row = direct_term(m, i, j);
    for (int q = 0; q < 4; q++) row += m->C[i][q] * S[q];
    if (force_w >= 0) {
        *value = on[force_w] ? row : 0.0;
        return true;
    }
    if ((i == OUT_ddz || i == OUT_ddtheta) && !(on[0] && on[1])) {
        const int r = i - OUT_ddz;
        const WheelsetContactSet *st = get_set(data, set_index(closed));
        double f = dF0[r];
        for (int w = 0; w < 2; w++)   /* a lifted wheel's rail pushes no more */
            if (!on[w] && (j == IN_r_L + w || j == IN_dr_L + w)) f = 0.0;
        double acc = m->Minv[r] * f;
        for (int q = 0; q < 4; q++) acc += st->A[2 + r][q] * S[q];
        *value = acc;
        return true;
    }
    *value = row;
    return true;
}

bool model_partial(const ModelInstance *comp, ValueReference unknown, ValueReference known,
                   double *value) {
    const WheelsetModel *m = &comp->st.data.m;
    const bool init = comp->st.state == StateInitializationMode;
    const int jk = index_of(IN_VR, N_IN, known), kk = index_of(STATE_VR, N_STATES, known);
    if (jk < 0 && !(kk >= 0 && comp->type == ModelExchange)) return false;   /* not a known */
    if (jk >= IN_ddr_L) {   /* the rails' ddr act over a step only: no output depends on them */
        *value = 0.0;
        return true;
    }
    /* issue 33 finding 7: the lift-off counts and flight times depend on no input or state
     * (piecewise constant in the knowns), N0_w (calculated parameters, initial unknowns) on
     * the parameters only */
    for (int w = 0; w < 2; w++)
        if (unknown == (ValueReference)(vr_n_liftoff_L + w) ||
            unknown == (ValueReference)(vr_t_flight_L + w) ||
            (init && unknown == (ValueReference)(vr_N0_L + w))) {
            *value = 0.0;
            return true;
        }
    if (init && jk >= 0 && comp->st.values[vr_start_on_inputs] != 0.0) {
        const int fw = unknown == vr_F_L ? 0 : unknown == vr_F_R ? 1 : -1;
        const int io = index_of(OUT_VR, N_OUT, unknown);
        if (fw >= 0 || io >= 0) return init_ramp_partial(comp, io, fw, jk, value);
        return false;
    }
    int closed[2];   /* the set of the outputs, not the stored one */
    output_set(comp, closed);
    const bool lifted = comp->st.values[vr_unilateral] != 0.0 && !(closed[0] && closed[1]);
    if (unknown == vr_F_L || unknown == vr_F_R) {   /* N_w's while on the rail, 0 while lifted */
        const int w = unknown == vr_F_L ? 0 : 1;
        if (!model_partial(comp, OUT_VR[OUT_N_L + w], known, value)) return false;
        if (comp->st.values[vr_unilateral] != 0.0 && !closed[w]) *value = 0.0;
        return true;
    }
    const int i = index_of(OUT_VR, N_OUT, unknown);   /* state derivatives are outputs too */
    if (i < 0) return false;
    if (lifted && (i == OUT_ddz || i == OUT_ddtheta))
        return lifted_acc_partial(comp, closed, i - OUT_ddz, known, value);
    const int j = index_of(IN_VR, N_IN, known);
    if (j >= 0) {
#if WHEELSET_MOTION   /* no jump in the outputs: co-simulation and model exchange alike */
        if (j >= IN_dr_L) *value = m->Ddr[i][j - IN_dr_L];
        else if (j >= IN_dw_L) *value = m->Ddw[i][j - IN_dw_L];
        else if (j >= IN_r_L) *value = m->Dr[i][j - IN_r_L];
        else *value = m->Dw[i][j - IN_w_L];
#else
        if (j >= IN_dr_L) *value = m->Ddr[i][j - IN_dr_L];
        else if (j >= IN_r_L)
            *value = comp->type == CoSimulation && !pulling(comp, j - IN_r_L)
                         ? m->Jr[i][j - IN_r_L] : m->Dr[i][j - IN_r_L];
        else *value = m->DQ[i][j - IN_Q_L];
#endif
        return true;
    }
    const int k = index_of(STATE_VR, N_STATES, known);
    if (k >= 0 && comp->type == ModelExchange) {
        *value = m->C[i][k];
        return true;
    }
    return false;
}
