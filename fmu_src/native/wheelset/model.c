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
 * Co-simulation: the exact step for inputs held over the step as r + dr (t - t_k) and Q
 * constant (the forces come with no rate): the augmented matrix exponential of linalg.c, as the
 * plate's. A rail height that differs from where the last step's hold ended, J = r - r_end,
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
 * a generic master reads them right straight after doStep. C11, no globals, no heap, libm
 * only. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "model.h"
#include "pyrepr.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add: the same bits on every target */
#endif

#define STATE_FLUSH 1e-250     /* smaller state components are set to 0 (as the plate's) */

static const unsigned PAR_VR[N_PAR] = PAR_VRS;
static const unsigned OUT_VR[N_OUT] = OUT_VRS;
static const unsigned IN_VR[N_IN] = IN_VRS;

#define D (&comp->st.data)
#define V (comp->st.values)

#if WHEELSET_MOTION
typedef struct { double w[2], dw[2], r[2], dr[2]; } Inputs;
#else
typedef struct { double Q[2], r[2], dr[2]; } Inputs;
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
    }
    return u;
}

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
static void outputs(ModelInstance *comp, const double s[4], const Inputs *u) {
    const WheelsetModel *m = &D->m;
    const double kc = m->p[PAR_k_c], bc = m->p[PAR_b_c];
    double sd[4], y[N_OUT];
    derivatives(m, s, u, sd);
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
}

/* ---- the model hooks of model.h ---------------------------------------------------------- */

void model_reset(ModelInstance *comp) {
    memset(D->s, 0, sizeof D->s);
    memset(D->r_end, 0, sizeof D->r_end);
#if WHEELSET_MOTION
    memset(D->w_end, 0, sizeof D->w_end);
    D->restart = 0;
#endif
    D->nDisc = D->nextDisc = 0;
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
    return true;
}

void model_initialize(ModelInstance *comp) {
    const Inputs u = inputs(comp);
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
}

void model_outputs(ModelInstance *comp) {
    const Inputs u = inputs(comp);
    double s[4];
    if (comp->type == CoSimulation && !WHEELSET_MOTION) post_jump(&D->m, D->s, D->r_end, u.r, s);
    else memcpy(s, D->s, sizeof s);   /* motion: the state before any jump */
    outputs(comp, s, &u);
}

void model_invalid_outputs(ModelInstance *comp) {
    for (int i = 0; i < N_OUT; i++) V[OUT_VR[i]] = NAN;
    V[vr_contact_lost] = 0.0;
}

/* the augmented system (s, F, F1): sd = A s + [0; M^-1] F, dF/dt = F1, dF1/dt = 0 */
static int discretise(const WheelsetModel *m, double dt, WheelsetDiscretisation *d) {
    LaMat Z, E;
    memset(Z, 0, sizeof Z);
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) Z[i][j] = m->A[i][j] * dt;
    for (int i = 0; i < 2; i++) {
        Z[2 + i][4 + i] = m->Minv[i] * dt;
        Z[4 + i][6 + i] = dt;
    }
    la_expm(8, Z, E);
    d->dt = dt;
    for (int i = 0; i < 4; i++) {
        for (int j = 0; j < 4; j++) d->Phi[i][j] = E[i][j];
        for (int j = 0; j < 2; j++) {
            d->Gamma0[i][j] = E[i][4 + j];
            d->Gamma1[i][j] = E[i][6 + j];
        }
    }
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 8; j++)
            if (!isfinite(E[i][j])) return 1;
    return 0;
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
    double sp[4], F0[2], F1[2], s_new[4], r_new[2];
    post_jump(&D->m, D->s, D->r_end, u.r, sp);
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
    bool finite = true;
    for (int i = 0; i < 4; i++) {
        double a = 0.0, b = 0.0, c = 0.0;
        for (int k = 0; k < 4; k++) a += d->Phi[i][k] * sp[k];
        for (int k = 0; k < 2; k++) b += d->Gamma0[i][k] * F0[k];
        for (int k = 0; k < 2; k++) c += d->Gamma1[i][k] * F1[k];
        s_new[i] = (a + b) + c;
        if (fabs(s_new[i]) < STATE_FLUSH) s_new[i] = 0.0;   /* no slow subnormal arithmetic */
        finite &= isfinite(s_new[i]) != 0;
    }
    for (int w = 0; w < 2; w++) {
        r_new[w] = u.r[w] + u.dr[w] * dt;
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
    return OK;
}

/* A saved state handed back by the host: the cache counters in range, the cached step sizes
 * valid, the state and the hold ends finite (the parameter-derived fields are rebuilt). */
bool model_check_data(const ModelData *d, char *why, size_t len);
bool model_check_data(const ModelData *d, char *why, size_t len) {
    return check_step_cache(d->nDisc, d->nextDisc, N_DISCRETISATIONS, &d->disc[0].dt,
                            sizeof d->disc[0], why, len) &&
           check_finite(d->s, 4, "wheelset state", why, len) &&
           check_finite(d->r_end, 2, "r_end", why, len)
#if WHEELSET_MOTION
           && check_finite(d->w_end, 2, "w_end", why, len)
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
    derivatives(&D->m, D->s, &u, dx);
}

static int index_of(const unsigned *vrs, int n, ValueReference vr) {
    for (int i = 0; i < n; i++)
        if (vrs[i] == vr) return i;
    return -1;
}

bool model_partial(const ModelInstance *comp, ValueReference unknown, ValueReference known,
                   double *value) {
    const WheelsetModel *m = &comp->st.data.m;
    const int i = index_of(OUT_VR, N_OUT, unknown);   /* state derivatives are outputs too */
    if (i < 0) return false;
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
            *value = comp->type == CoSimulation ? m->Jr[i][j - IN_r_L] : m->Dr[i][j - IN_r_L];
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
