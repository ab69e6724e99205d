/* model.c of the plate FMUs: the FMI variables of config.h <-> the physics of plate_model.h.
 *
 * Co-simulation: doStep is plate_step (exact first-order hold with the damper-jump rule) with a
 * cached discretisation for the step size; outputs are right-continuous (the state just after
 * the inputs of the current time have acted: plate_post_jump), as in the pythonfmu plate.
 * With continuous_inputs (closed loops: h, dh another component's states) a mismatch between
 * new inputs and where the last hold ended is the master's sampling, not a step of h: it is
 * ramped out over the step with no jump (continuous_step) and the outputs are those of the
 * state before any jump, so w, dw depend on no input (as the spring wheelset's h, dh).
 * Model exchange: states s = (w, phi_x, phi_y, dw, dphi_x, dphi_y), derivatives from
 * plate_derivatives, outputs from the state with no jump: a host solver sees a step of h
 * without the damper impulse unless dh carries it.
 * Parameter unilateral (lift-off, plate_contact.h): co-simulation steps through every contact
 * event exactly (contact_step) and logs each under logEvents; model exchange has the event
 * indicators z_j = Q_j and switches the contact set in event mode (no state jump). The
 * unilateral code is in the functions named unilateral_* below. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

static const unsigned PAR_VR[N_PAR] = PAR_VRS;
static const unsigned OUT_VR[N_OUT] = OUT_VRS;
static const unsigned IN_VR[N_IN] = IN_VRS;
static const unsigned Q0_VR[4] = {vr_Q0_1, vr_Q0_2, vr_Q0_3, vr_Q0_4};

#define D (&comp->st.data)
#define V (comp->st.values)

/* continuous_inputs: co-simulation inputs are another component's continuous states */
static bool continuous_inputs(const ModelInstance *comp) {
    return comp->type == CoSimulation && comp->st.values[vr_continuous_inputs] != 0.0;
}
static bool unilateral(const ModelInstance *comp) { return comp->st.values[vr_unilateral] != 0.0; }
static void unilateral_initialize(ModelInstance *comp, const double h[4], const double dh[4]);
static void unilateral_outputs(ModelInstance *comp, const double h[4], const double dh[4],
                               double y[N_OUT]);
static Status unilateral_do_step(ModelInstance *comp, const PlateDiscretisation *d, double dt,
                                 char *failure, size_t len);

static void inputs(const ModelInstance *comp, double h[4], double dh[4]) {
    for (int j = 0; j < 4; j++) {
        h[j] = comp->st.values[IN_VR[IN_h1 + j]];
        dh[j] = comp->st.values[IN_VR[IN_dh1 + j]];
    }
}

void model_reset(ModelInstance *comp) {
    memset(D->s, 0, sizeof D->s);
    memset(D->h_end, 0, sizeof D->h_end);
    D->nDisc = D->nextDisc = 0;
}

bool model_parameters(ModelInstance *comp, char *failure, size_t len) {
    double p[N_PAR];
    if (V[vr_unilateral] != 0.0 && V[vr_continuous_inputs] != 0.0) {   /* two input rules */
        snprintf(failure, len, "unilateral = true with continuous_inputs = true: lift-off steps "
                 "keep the exact damper-jump rule; set continuous_inputs = false");
        return false;
    }
    for (int i = 0; i < N_PAR; i++) p[i] = V[PAR_VR[i]];
    D->nDisc = D->nextDisc = 0;   /* every cached exponential belongs to the old parameters */
    if (plate_model_build(&D->m, p, V[vr_xA], V[vr_yA], failure, len) != 0) {
        for (int j = 0; j < 4; j++) V[Q0_VR[j]] = NAN;
        return false;
    }
    for (int j = 0; j < 4; j++) V[Q0_VR[j]] = D->m.Q0[j];
    contact_reset_sets(&D->m, &D->sets);   /* the contact sets belong to the old parameters */
    for (int j = 0; j < 4; j++)   /* plate3dof.validity.static_load_flags: the run goes on */
        if (!(D->m.Q0[j] > 0))
            logMessage(comp, Warning, LOG_STATUS_WARNING, "results outside the model's validity: "
                       "static_load: Q0_%d = %.6g N <= 0: the gravity centre lies outside the "
                       "supports and the plate hangs on a spring", j + 1, D->m.Q0[j]);
    /* a jump J of h moves the state by Br J, so d y / d h = C Br + Dh at a communication point */
    for (int i = 0; i < N_OUT; i++)
        for (int j = 0; j < 4; j++) {
            double sum = D->m.Dh[i][j];
            for (int k = 0; k < 6; k++) sum += D->m.C[i][k] * D->m.Br[k][j];
            D->Jh[i][j] = sum;
        }
    return true;
}

void model_initialize(ModelInstance *comp) {
    double h[4], dh[4];
    inputs(comp, h, dh);
    if (V[vr_start_on_inputs] != 0.0 && V[vr_start_on_ramp] != 0.0) {
        plate_on_ramp(&D->m, h, dh, D->s);   /* riding h(t0) + dh(t0) t: no jump, no transient */
        memcpy(D->h_end, h, sizeof h);
    } else if (V[vr_start_on_inputs] != 0.0) {   /* at rest in equilibrium on h(t0): no jump at t0 */
        plate_equilibrium(&D->m, h, D->s);
        memcpy(D->h_end, h, sizeof h);
    } else {                               /* at rest on h = 0: h(t0) != 0 acts as a Heaviside */
        memset(D->s, 0, sizeof D->s);
        memset(D->h_end, 0, sizeof D->h_end);
    }
    unilateral_initialize(comp, h, dh);
}

void model_outputs(ModelInstance *comp) {
    double h[4], dh[4], s[6], y[N_OUT];
    inputs(comp, h, dh);
    if (unilateral(comp)) {
        unilateral_outputs(comp, h, dh, y);
    } else {
        if (comp->type == CoSimulation && !continuous_inputs(comp))
            plate_post_jump(&D->m, D->s, D->h_end, h, s);
        else memcpy(s, D->s, sizeof s);   /* continuous inputs, model exchange: no jump */
        plate_outputs(&D->m, s, h, dh, y);
        for (int j = 0; j < 4; j++) {   /* the linear model: always in contact, F_j = Q_j */
            V[vr_contact1 + j] = 1.0;
            V[vr_F1 + j] = y[OUT_Q1 + j];
            V[vr_n_liftoff1 + j] = V[vr_t_flight1 + j] = 0.0;
            V[vr_z1 + j] = 1.0;
        }
    }
    V[vr_liftoff] = plate_liftoff(y) ? 1.0 : 0.0;
    for (int i = 0; i < N_OUT; i++) V[OUT_VR[i]] = y[i];
}

void model_invalid_outputs(ModelInstance *comp) {
    for (int i = 0; i < N_OUT; i++) V[OUT_VR[i]] = NAN;
    V[vr_liftoff] = 0.0;
    for (int j = 0; j < 4; j++) {
        V[vr_contact1 + j] = 1.0;
        V[vr_F1 + j] = V[vr_n_liftoff1 + j] = V[vr_t_flight1 + j] = V[vr_z1 + j] = NAN;
    }
}

/* The highest natural frequency [Hz]: the largest eigenvalue of Minv K (similar to a symmetric
 * positive semi-definite matrix) by power iteration; only for a new step size. */
static double highest_frequency(const PlateModel *m) {
    return sqrt(plate_largest_eigenvalue(m->Minv, m->K)) / (2.0 * 3.14159265358979323846);
}

/* continuous_inputs: one exact step in which the springs see the new samples, h + dh (t - t_k),
 * and the dampers the rate dh + J / dt, J = h - h_end the mismatch with where the last hold
 * ended: the damper's impulse b J is spread over the step instead of a jump at t_k (the
 * dampers' total impulse stays b times the total travel, as with the jump rule), so the state
 * is continuous at t_k and the outputs w, dw depend on no input. Springs on the samples, not
 * on a ramp from h_end: the axle boxes ring at 190 Hz, and a ramp from the extrapolation would
 * hand the springs a lag of O(omega^2 dt^2) of that motion. (plate3dof.motion_coupling.step_spread) */
static int continuous_step(const PlateModel *m, const PlateDiscretisation *d, double s[6],
                           double h_end[4], const double h[4], const double dh[4]) {
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    double F0[3], F1[3], s_new[6], end[4];
    int finite = 1;
    for (int a = 0; a < 3; a++) {   /* F = G (k h + b rate): support by support, as plate_step */
        double f0 = 0.0, f1 = 0.0;
        for (int j = 0; j < 4; j++) {
            double rate = dh[j] + (h[j] - h_end[j]) / d->dt;
            f0 += (m->G[a][j] * k[j]) * h[j] + (m->G[a][j] * b[j]) * rate;
            f1 += (m->G[a][j] * k[j]) * dh[j];
        }
        F0[a] = f0;
        F1[a] = f1;
    }
    for (int i = 0; i < 6; i++) {
        double u = 0.0, v = 0.0, w = 0.0;
        for (int c = 0; c < 6; c++) u += d->Phi[i][c] * s[c];
        for (int a = 0; a < 3; a++) v += d->Gamma0[i][a] * F0[a];
        for (int a = 0; a < 3; a++) w += d->Gamma1[i][a] * F1[a];
        s_new[i] = (u + v) + w;
        if (fabs(s_new[i]) < 1e-250) s_new[i] = 0.0;   /* plate_step's STATE_FLUSH */
        finite &= isfinite(s_new[i]) != 0;
    }
    for (int j = 0; j < 4; j++) {
        end[j] = h[j] + dh[j] * d->dt;
        finite &= isfinite(end[j]) != 0;
    }
    if (!finite) return 1;
    memcpy(s, s_new, sizeof s_new);
    memcpy(h_end, end, sizeof end);
    return 0;
}

Status model_do_step(ModelInstance *comp, double dt, char *failure, size_t len) {
    const PlateDiscretisation *d = NULL;
    for (int i = 0; i < D->nDisc; i++)
        if (D->disc[i].dt == dt) { d = &D->disc[i]; break; }
    /* a new step size's exponential is computed aside and cached only once the step succeeded:
     * a refused step leaves the instance (its cache too) as it was */
    PlateDiscretisation fresh;
    if (!d) {
        if (plate_discretise(&D->m, dt, &fresh) != 0) {
            snprintf(failure, len, "the matrix exponential for step size %.17g overflows in "
                     "double precision (the plate's parameters are too extreme for it)", dt);
            return Error;
        }
        double f3 = highest_frequency(&D->m);   /* plate3dof.validity.sampling_flags */
        if (f3 > 0 && 10.0 * dt > (1.0 + 1e-12) / f3)
            logMessage(comp, Warning, LOG_STATUS_WARNING, "results outside the model's validity: "
                       "coarse_sampling: outputs every %g s, %.3g points a period of the highest "
                       "natural frequency %.4g Hz: peaks are missed; a step dt <= %.3g s resolves "
                       "them", dt, 1.0 / (f3 * dt), f3, 0.1 / f3);
    }
    double h[4], dh[4];
    inputs(comp, h, dh);
    if (unilateral(comp)) {
        Status s = unilateral_do_step(comp, d ? d : &fresh, dt, failure, len);
        if (s != OK) return s;
    } else if ((continuous_inputs(comp)
                    ? continuous_step(&D->m, d ? d : &fresh, D->s, D->h_end, h, dh)
                    : plate_step(&D->m, d ? d : &fresh, D->s, D->h_end, h, dh)) != 0) {
        /* s, h_end untouched */
        snprintf(failure, len, "the new state would not be finite (overflow)");
        return Error;
    }
    if (!d) {
        D->disc[D->nextDisc] = fresh;
        D->nextDisc = (D->nextDisc + 1) % N_DISCRETISATIONS;
        if (D->nDisc < N_DISCRETISATIONS) D->nDisc++;
    }
    return OK;
}

/* the contact state and the sets' cache counters of a saved state (model_check_data) */
static bool unilateral_check_data(const ModelData *d, char *why, size_t len) {
    const ContactState *c = &d->contact;
    for (int j = 0; j < 4; j++) {
        if (c->closed[j] != 0 && c->closed[j] != 1) {
            snprintf(why, len, "contact state of support %d holds %d (0 or 1 expected)", j + 1,
                     c->closed[j]);
            return false;
        }
        if (!(c->n_liftoff[j] >= 0 && c->n_liftoff[j] == floor(c->n_liftoff[j]) &&
              c->n_liftoff[j] < 1e15)) {
            snprintf(why, len, "lift-off count of support %d is %.17g (a whole number >= 0 "
                     "expected)", j + 1, c->n_liftoff[j]);
            return false;
        }
    }
    if (!check_finite(c->t_flight, 4, "t_flight", why, len) ||
        !check_finite(c->t_open, 4, "t_open", why, len))
        return false;
    for (int i = 0; i < CONTACT_SETS; i++) {
        const ContactSet *st = &d->sets.set[i];
        if (st->valid != 0 && st->valid != 1) {
            snprintf(why, len, "contact set %d: flag valid holds %d (0 or 1 expected)", i, st->valid);
            return false;
        }
        if (st->valid && !check_step_cache(st->nDisc, st->nextDisc, CONTACT_DISC_SLOTS,
                                           &st->disc[0].dt, sizeof st->disc[0], why, len))
            return false;
    }
    return true;
}

bool model_check_data(const ModelData *d, char *why, size_t len) {
    return check_step_cache(d->nDisc, d->nextDisc, N_DISCRETISATIONS, &d->disc[0].dt,
                            sizeof d->disc[0], why, len) &&
           check_finite(d->s, 6, "plate state", why, len) &&
           check_finite(d->h_end, 4, "h_end", why, len) && unilateral_check_data(d, why, len);
}

void model_get_states(const ModelInstance *comp, double x[]) {
    memcpy(x, comp->st.data.s, 6 * sizeof(double));
}

void model_set_states(ModelInstance *comp, const double x[]) {
    memcpy(D->s, x, sizeof D->s);
}

void model_get_derivatives(ModelInstance *comp, double dx[]) {
    double h[4], dh[4];
    inputs(comp, h, dh);
    if (unilateral(comp)) {
        /* the outputs' own computation (unilateral_outputs in model exchange: plate_outputs,
         * then contact_outputs' accelerations from the forces transmitted), so that
         * GetDerivatives and GetReal of dw.. ddphi_y give the same bits (issue 33 finding 12;
         * contact_derivatives' A s + M^-1 F differed in the last bits) */
        double y[N_OUT], F[4];
        plate_outputs(&D->m, D->s, h, dh, y);
        contact_outputs(&D->m, D->contact.closed, y, F);
        for (int i = 0; i < 6; i++) dx[i] = y[OUT_dw + i];
        return;
    }
    plate_derivatives(&D->m, D->s, h, dh, dx);
}

/* Model exchange with a support open: the accelerations are those of the contact set
 * (contact_acc_partial); every other output and the closed set: the linear map's */
static bool unilateral_partial(const ModelInstance *comp, int out, int in, int state,
                               double *value) {
    const ModelData *d = &comp->st.data;
    const int *c = d->contact.closed;
    if (comp->type != ModelExchange || !unilateral(comp) || (c[0] && c[1] && c[2] && c[3]) ||
        (in < 0 && state < 0))
        return false;
    double r[3] = {0, 0, 0};
    if (out >= OUT_ddw && out < OUT_ddw + 3) r[out - OUT_ddw] = 1.0;
    else if (out >= OUT_ddw1 && out < OUT_ddw1 + 4)
        for (int a = 0; a < 3; a++) r[a] = d->m.G[a][out - OUT_ddw1];
    else if (out == OUT_ddwA)
        for (int a = 0; a < 3; a++) r[a] = d->m.gA[a];
    else
        return false;
    *value = in >= 0 ? contact_acc_partial(&d->m, c, r, 0, in % 4, in >= IN_dh1)
                     : contact_acc_partial(&d->m, c, r, state, -1, 0);
    return true;
}

static int index_of(const unsigned *vrs, int n, ValueReference vr) {
    for (int i = 0; i < n; i++)
        if (vrs[i] == vr) return i;
    return -1;
}

/* d y_i / d known for a state sensitivity S = d s / d known (the state the outputs are
 * evaluated at) and the direct term of input j_in (-1: a state; rate: dh_j), in the order of
 * model_parameters' Jh (Dh first, then C S), so that the jump rule's column is Jh's bits */
static double output_row(const PlateModel *m, int i, const double S[6], int j_in, int rate) {
    double sum = j_in < 0 ? 0.0 : (rate ? m->Dr[i][j_in] : m->Dh[i][j_in]);
    for (int k = 0; k < 6; k++) sum += m->C[i][k] * S[k];
    return sum;
}

/* The unilateral outputs' partials (issue 33 finding 9): the piecewise law differentiated on
 * the side the current contact state is on. The state the outputs see moves with the known by
 * S: in initialization mode through the initial state (model_initialize: the ramp, the
 * equilibrium on h, or rest on h = 0), in co-simulation through the damper jump of a pushing
 * step of h (a pulling one, h_j < h_end_j, transmits none: its side's derivative is 0; at
 * h_j = h_end_j the jump rule is the pushing side's); the contact set is the one the outputs
 * use (co-simulation: after the inputs of this time acted). Then Q_j moves by its row, F_j by
 * Q_j's while closed (0 open), the accelerations by M^-1 sum_closed g_j dQ_j. */
static bool unilateral_law_partial(const ModelInstance *comp, int out, int force, int j, int k,
                                   double *value) {
    const ModelData *d = &comp->st.data;
    const PlateModel *m = &d->m;
    const bool init = comp->st.state == StateInitializationMode;
    const bool soi = comp->st.values[vr_start_on_inputs] != 0.0;
    const bool ramp = soi && comp->st.values[vr_start_on_ramp] != 0.0;
    const int jj = j >= 0 ? j % 4 : -1, rate = j >= IN_dh1;
    double S[6] = {0, 0, 0, 0, 0, 0}, h[4], dh[4];
    inputs(comp, h, dh);
    ContactState c = d->contact;
    if (comp->type == CoSimulation) {   /* unilateral_outputs' contact set */
        double s[6], h_end[4];
        memcpy(s, d->s, sizeof s);
        memcpy(h_end, d->h_end, sizeof h_end);
        contact_apply(m, &d->sets, &c, s, h_end, h, dh, comp->st.time, NULL, NULL);
    }
    if (k >= 0) {
        S[k] = 1.0;
    } else {
        if (init && ramp) {
            double e[8] = {0, 0, 0, 0, 0, 0, 0, 0};
            e[j] = 1.0;
            plate_on_ramp(m, e, e + 4, S);
        } else if (init && soi && !rate) {
            double e[4] = {0, 0, 0, 0};
            e[jj] = 1.0;
            plate_equilibrium(m, e, S);
        }
        /* the jump J = h - h_end at this communication point (none with start_on_inputs in
         * initialization mode: h_end follows h there) */
        if (comp->type == CoSimulation && !rate && !(init && soi) && !(h[jj] - d->h_end[jj] < 0))
            for (int r = 0; r < 6; r++) S[r] += m->Br[r][jj];
    }
    double dQ[4];
    for (int q = 0; q < 4; q++) dQ[q] = output_row(m, OUT_Q1 + q, S, jj, rate);
    if (force >= 0) {
        *value = c.closed[force] ? dQ[force] : 0.0;
        return true;
    }
    const bool all = c.closed[0] && c.closed[1] && c.closed[2] && c.closed[3];
    double r[3] = {0, 0, 0};
    int acc = 1;
    if (out >= OUT_ddw && out < OUT_ddw + 3) r[out - OUT_ddw] = 1.0;
    else if (out >= OUT_ddw1 && out < OUT_ddw1 + 4)
        for (int a = 0; a < 3; a++) r[a] = m->G[a][out - OUT_ddw1];
    else if (out == OUT_ddwA)
        for (int a = 0; a < 3; a++) r[a] = m->gA[a];
    else acc = 0;
    if (!acc || all) {   /* kinematic, or every support closed: the linear output's row */
        *value = output_row(m, out, S, jj, rate);
        return true;
    }
    double f[3], qdd[3];   /* contact_outputs: qdd = M^-1 (sum_closed F_j g_j - m g e1) */
    for (int a = 0; a < 3; a++) {
        double sum = 0.0;
        for (int q = 0; q < 4; q++) sum += (c.closed[q] ? dQ[q] : 0.0) * m->G[a][q];
        f[a] = sum;
    }
    for (int a = 0; a < 3; a++)
        qdd[a] = m->Minv[a][0] * f[0] + m->Minv[a][1] * f[1] + m->Minv[a][2] * f[2];
    *value = r[0] * qdd[0] + r[1] * qdd[1] + r[2] * qdd[2];
    return true;
}

static int force_index(ValueReference vr) {
    for (int q = 0; q < 4; q++)
        if (vr == (ValueReference)(vr_F1 + q)) return q;
    return -1;
}

bool model_partial(const ModelInstance *comp, ValueReference unknown, ValueReference known,
                   double *value) {
    const ModelData *d = &comp->st.data;
    const int j = index_of(IN_VR, N_IN, known), k = index_of(STATE_VR, N_STATES, known);
    if (j < 0 && !(k >= 0 && comp->type == ModelExchange)) return false;   /* not a known */
    const bool init = comp->st.state == StateInitializationMode;
    /* issue 33 finding 7: the unknowns besides the outputs' table. The lift-off counts and the
     * flight times depend on no input or state (counted events, time spent open: piecewise
     * constant in the knowns, or in time only); Q0_j (a calculated parameter, an initial
     * unknown) on the parameters only */
    for (int q = 0; q < 4; q++)
        if (unknown == (ValueReference)(vr_n_liftoff1 + q) ||
            unknown == (ValueReference)(vr_t_flight1 + q) ||
            (init && unknown == Q0_VR[q])) {
            *value = 0.0;
            return true;
        }
    const int force = force_index(unknown);
    int i = index_of(OUT_VR, N_OUT, unknown);   /* state derivatives are outputs too */
    if (i < 0 && force < 0) return false;
    if (unilateral(comp)) {
        /* model exchange outside initialization: the contact set's accelerations as before */
        if (comp->type == ModelExchange && !init && i >= 0 &&
            unilateral_partial(comp, i, j, k, value))
            return true;
        if (comp->type == CoSimulation || init || force >= 0)
            return unilateral_law_partial(comp, i, force, j, k, value);
    }
    if (force >= 0) i = OUT_Q1 + force;   /* the linear model: always in contact, F_j = Q_j */
    if (j >= 0) {
        const bool ramp = init && comp->st.values[vr_start_on_inputs] != 0.0 &&
                          comp->st.values[vr_start_on_ramp] != 0.0;
        if (ramp) {
            /* the initial state rides the ramp of (h, dh) (model_initialize), linear in both:
             * d y / d u_j = C s_ramp(e_j) + (Dh | Dr) */
            double e[8] = {0, 0, 0, 0, 0, 0, 0, 0}, s0[6];
            e[j] = 1.0;
            plate_on_ramp(&d->m, e, e + 4, s0);
            double sum = j >= IN_dh1 ? d->m.Dr[i][j - IN_dh1] : d->m.Dh[i][j];
            for (int q = 0; q < 6; q++) sum += d->m.C[i][q] * s0[q];
            *value = sum;
        } else if (j >= IN_dh1) {
            *value = d->m.Dr[i][j - IN_dh1];
        } else if (init && comp->st.values[vr_start_on_inputs] != 0.0) {
            /* the initial state is the equilibrium on h (model_initialize), with no jump: y
             * moves with h through it, d y / d h_j = C s_eq(e_j) + Dh (s_eq is linear in h) */
            double e[4] = {0, 0, 0, 0}, s_eq[6];
            e[j] = 1.0;
            plate_equilibrium(&d->m, e, s_eq);
            double sum = d->m.Dh[i][j];
            for (int q = 0; q < 6; q++) sum += d->m.C[i][q] * s_eq[q];
            *value = sum;
        } else {
            /* co-simulation: through the jump rule, unless the inputs are continuous */
            *value = comp->type == CoSimulation && !continuous_inputs(comp) ? d->Jh[i][j]
                                                                             : d->m.Dh[i][j];
        }
        return true;
    }
    *value = d->m.C[i][k];
    return true;
}

/* ---- lift-off (parameter unilateral): plate_contact.h ------------------------------------------ */

static void unilateral_initialize(ModelInstance *comp, const double h[4], const double dh[4]) {
    ContactState *c = &D->contact;
    memset(c, 0, sizeof *c);
    double Q[4], zero[4] = {0, 0, 0, 0};
    /* from the state before any jump at t0 (plate3dof.unilateral): on h_end at rest; inputs
     * that differ at t0 switch at the first communication point (CS) or in the initial event
     * iteration (ME) */
    (void)h; (void)dh;
    contact_Q(&D->m, D->s, D->h_end, zero, Q);
    for (int j = 0; j < 4; j++) c->closed[j] = Q[j] >= 0;
}

static void unilateral_outputs(ModelInstance *comp, const double h[4], const double dh[4],
                               double y[N_OUT]) {
    ContactState c = D->contact;
    double s[6];
    memcpy(s, D->s, sizeof s);
    if (comp->type == CoSimulation) {
        /* the state just after the inputs of this time acted: the contact switches too */
        double h_end[4];
        memcpy(h_end, D->h_end, sizeof h_end);
        contact_apply(&D->m, &D->sets, &c, s, h_end, h, dh, comp->st.time, NULL, NULL);
    }
    plate_outputs(&D->m, s, h, dh, y);
    double F[4];
    contact_outputs(&D->m, c.closed, y, F);
    for (int j = 0; j < 4; j++) {
        V[vr_contact1 + j] = c.closed[j] ? 1.0 : 0.0;
        V[vr_F1 + j] = F[j];
        V[vr_n_liftoff1 + j] = c.n_liftoff[j];
        V[vr_t_flight1 + j] = c.t_flight[j] +
            (comp->type == ModelExchange && !c.closed[j] ? comp->st.time - c.t_open[j] : 0.0);
        V[vr_z1 + j] = y[OUT_Q1 + j];
    }
}

/* the events of one step, logged once the step has succeeded */
#define EVENT_LOG_MAX 64
typedef struct {
    int n, dropped;
    double t[EVENT_LOG_MAX];
    int support[EVENT_LOG_MAX], closing[EVENT_LOG_MAX];
} EventBuffer;

static void buffer_event(void *ctx, double t, int support, int closing) {
    EventBuffer *b = (EventBuffer *)ctx;
    if (b->n == EVENT_LOG_MAX) { b->dropped++; return; }
    b->t[b->n] = t;
    b->support[b->n] = support;
    b->closing[b->n] = closing;
    b->n++;
}

static void log_events(ModelInstance *comp, const EventBuffer *b) {
    for (int i = 0; i < b->n; i++)
        logMessage(comp, OK, LOG_EVENTS, "contact event at t = %.17g s: support %d %s", b->t[i],
                   b->support[i] + 1, b->closing[i] ? "closes (lands)" : "opens (lifts off)");
    if (b->dropped)
        logMessage(comp, OK, LOG_EVENTS, "... and %d more contact events in this step", b->dropped);
}

static Status unilateral_do_step(ModelInstance *comp, const PlateDiscretisation *d, double dt,
                                 char *failure, size_t len) {
    double h[4], dh[4], s[6], h_end[4];
    inputs(comp, h, dh);
    memcpy(s, D->s, sizeof s);
    memcpy(h_end, D->h_end, sizeof h_end);
    ContactState c = D->contact;
    EventBuffer events;   /* only n entries are read: no clearing of the arrays per step */
    events.n = events.dropped = 0;
    const double t = comp->st.time;
    contact_apply(&D->m, &D->sets, &c, s, h_end, h, dh, t, buffer_event, &events);
    const int n_apply = events.n + events.dropped;
    int r = contact_step(&D->m, &D->sets, d, &c, s, h_end, h, dh, t, dt, buffer_event, &events);
    if (r == 2) {
        snprintf(failure, len, "more than %d contact events inside the step [%.17g, %.17g] s: a "
                 "chattering contact (the Zeno rule of plate3dof.unilateral)", CONTACT_MAX_EVENTS,
                 t, t + dt);
        return Error;
    }
    if (r == 4) {
        snprintf(failure, len, "the event search inside the step [%.17g, %.17g] s ran past its "
                 "work budget (%ld matrix exponentials) after %d contact events: a chattering "
                 "contact (the Zeno rule of plate3dof.unilateral, bounded in work)", t, t + dt, CONTACT_MAX_WORK / CONTACT_WORK_EXP,
                 events.n + events.dropped - n_apply);
        return Error;
    }
    if (r != 0) {
        snprintf(failure, len, "the new state would not be finite (overflow)");
        return Error;
    }
    memcpy(D->s, s, sizeof s);
    memcpy(D->h_end, h_end, sizeof h_end);
    D->contact = c;
    log_events(comp, &events);
    return OK;
}

/* ---- model exchange events ---------------------------------------------------------------------- */

void model_get_event_indicators(ModelInstance *comp, double z[]) {
    double h[4], dh[4], Q[4];
    inputs(comp, h, dh);
    contact_Q(&D->m, D->s, h, dh, Q);
    for (int j = 0; j < 4; j++) z[j] = unilateral(comp) ? Q[j] : 1.0;
}

bool model_update_discrete_states(ModelInstance *comp) {
    if (!unilateral(comp)) return false;
    double h[4], dh[4], Q[4], dQ[4], band = 0.0;
    inputs(comp, h, dh);
    contact_Q(&D->m, D->s, h, dh, Q);
    ContactState *c = &D->contact;
    contact_rates(&D->m, &D->sets, c->closed, D->s, h, dh, dQ);
    for (int j = 0; j < 4; j++) band = fmax(band, 1e-12 * fabs(D->m.Q0[j]));
    bool changed = false;
    for (int j = 0; j < 4; j++) {
        /* the sign of Q_j decides; at the zero itself (a host's root finder may hand the state
         * with Q_j = 0 exactly, or a rounding short of it, and will not report that zero
         * again) the direction Q_j moves in along the current set decides */
        bool open = c->closed[j] && (Q[j] < -band || (Q[j] <= band && dQ[j] < 0));
        bool close = !c->closed[j] && (Q[j] > band || (Q[j] >= -band && dQ[j] > 0));
        if (!open && !close) continue;
        c->closed[j] = close;
        if (open) {
            c->n_liftoff[j] += 1.0;
            c->t_open[j] = comp->st.time;
        } else {
            c->t_flight[j] += comp->st.time - c->t_open[j];
        }
        changed = true;
        logMessage(comp, OK, LOG_EVENTS, "contact event at t = %.17g s: support %d %s",
                   comp->st.time, j + 1, close ? "closes (lands)" : "opens (lifts off)");
    }
    return changed;
}
