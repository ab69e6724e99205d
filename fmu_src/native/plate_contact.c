/* plate_contact.c: the plate on unilateral supports (see plate_contact.h; the library's
 * plate3dof.unilateral, docs/liftoff.md). C11, no globals, no heap, libm only. */
#include "plate_contact.h"
#include "linalg.h"
#include "root_brent.h"

#include <math.h>
#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add: the same bits on every target */
#endif

#define SIMULTANEOUS 1e-12     /* s: zeros closer than this switch together */
#ifndef STATE_FLUSH
#define STATE_FLUSH 1e-250     /* as plate_step */
#endif

int contact_index(const int closed[4])
{
    return (closed[0] ? 1 : 0) | (closed[1] ? 2 : 0) | (closed[2] ? 4 : 0) | (closed[3] ? 8 : 0);
}

void contact_reset_sets(const PlateModel *m, ContactSets *cs)
{
    double big = 0.0;
    for (int j = 0; j < 4; j++) big = fmax(big, fabs(m->Q0[j]));
    cs->tol = CONTACT_ZENO_TOL * big;
    for (int i = 0; i < CONTACT_SETS; i++) cs->set[i].valid = 0;
}

/* sum_j c_j g_j g_j^T support by support (plate_model.c's support_sum) */
static void support_sum(const double G[3][4], const double c[4], double S[3][3])
{
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            double s = 0.0;
            for (int j = 0; j < 4; j++) s += c[j] * (G[a][j] * G[b][j]);
            S[a][b] = s;
        }
}

/* the set of index i, built on first use */
static const ContactSet *get_set(const PlateModel *m, ContactSets *cs, int i)
{
    ContactSet *st = &cs->set[i];
    if (st->valid) return st;
    memset(st, 0, sizeof *st);
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    for (int j = 0; j < 4; j++) {
        int on = (i >> j) & 1;
        st->kc[j] = on ? k[j] : 0.0;
        st->bc[j] = on ? b[j] : 0.0;
    }
    double K[3][3], B[3][3];
    if (i == CONTACT_ALL_CLOSED) {   /* the linear model itself, bit for bit */
        memcpy(st->A, m->A, sizeof st->A);
        memcpy(K, m->K, sizeof K);
        memcpy(B, m->B, sizeof B);
    } else {
        support_sum(m->G, st->kc, K);
        support_sum(m->G, st->bc, B);
        memset(st->A, 0, sizeof st->A);
        for (int r = 0; r < 3; r++) {
            st->A[r][3 + r] = 1.0;
            for (int c = 0; c < 3; c++) {
                double sk = 0.0, sb = 0.0;
                for (int a = 0; a < 3; a++) {
                    sk += -m->Minv[r][a] * K[a][c];
                    sb += -m->Minv[r][a] * B[a][c];
                }
                st->A[3 + r][c] = sk;
                st->A[3 + r][3 + c] = sb;
            }
        }
        for (int a = 0; a < 3; a++) {
            double s = 0.0;
            for (int j = 0; j < 4; j++)
                if (!((i >> j) & 1)) s -= m->Q0[j] * m->G[a][j];
            st->f[a] = s;
            if (s != 0.0) st->affine = 1;
        }
    }
    /* |lambda| of lambda^2 m + lambda b + k = 0 (Rayleigh quotients of M, B, K) is at most
     * max(sqrt(k/m), b/m) <= max(sqrt(eig Minv K), eig Minv B): a bound of the spectral radius */
    double rho = fmax(sqrt(plate_largest_eigenvalue(m->Minv, K)), plate_largest_eigenvalue(m->Minv, B));
    st->h_sample = rho > 0 ? 0.5 / rho : INFINITY;
    st->valid = 1;
    return st;
}

/* the exact step of length tau for set st (the augmented exponential of plate_discretise),
 * counted in *work against the step's budget (CONTACT_MAX_WORK) by its cost: CONTACT_WORK_EXP
 * and CONTACT_WORK_SQUARING for each of its squarings */
static int discretise(const PlateModel *m, const ContactSet *st, double tau, PlateDiscretisation *d,
                      long *work)
{
    int squarings = 0;
    const int bad = plate_discretise_system(st->A, m->Minv, tau, d, &squarings);
    *work += CONTACT_WORK_EXP + CONTACT_WORK_SQUARING * (long)squarings;
    return bad;
}

/* the cached discretisation of set i for length tau (the model's own d_dt for the closed set) */
static const PlateDiscretisation *cached(const PlateModel *m, ContactSets *cs, int i, double tau,
                                         const PlateDiscretisation *d_dt, long *work)
{
    if (i == CONTACT_ALL_CLOSED && d_dt && d_dt->dt == tau) return d_dt;
    ContactSet *st = &cs->set[i];
    for (int k = 0; k < st->nDisc; k++)
        if (st->disc[k].dt == tau) return &st->disc[k];
    PlateDiscretisation fresh;
    if (discretise(m, st, tau, &fresh, work)) return NULL;
    PlateDiscretisation *slot = &st->disc[st->nextDisc];
    *slot = fresh;
    st->nextDisc = (st->nextDisc + 1) % CONTACT_DISC_SLOTS;
    if (st->nDisc < CONTACT_DISC_SLOTS) st->nDisc++;
    return slot;
}

/* F = (G diag(c)) v in plate_model.c's order */
static void gen_force(const PlateModel *m, const double c[4], const double v[4], double F[3])
{
    for (int a = 0; a < 3; a++) {
        double s = 0.0;
        for (int j = 0; j < 4; j++) s += (m->G[a][j] * c[j]) * v[j];
        F[a] = s;
    }
}

/* s_out = state after d->dt from s with input u + du t in set st: plate_step's arithmetic (bit
 * for bit it in the closed set) with the set's affine force */
static int advance(const PlateModel *m, const ContactSet *st, const PlateDiscretisation *d,
                   const double s[6], const double u[4], const double du[4], double s_out[6])
{
    double Fk[3], Fb[3], F0[3], F1[3];
    gen_force(m, st->kc, u, Fk);
    gen_force(m, st->bc, du, Fb);
    gen_force(m, st->kc, du, F1);
    for (int a = 0; a < 3; a++) F0[a] = Fk[a] + Fb[a];
    if (st->affine)
        for (int a = 0; a < 3; a++) F0[a] = F0[a] + st->f[a];
    int finite = 1;
    for (int i = 0; i < 6; i++) {
        double x = 0.0, v = 0.0, w = 0.0;
        for (int c = 0; c < 6; c++) x += d->Phi[i][c] * s[c];
        for (int a = 0; a < 3; a++) v += d->Gamma0[i][a] * F0[a];
        for (int a = 0; a < 3; a++) w += d->Gamma1[i][a] * F1[a];
        s_out[i] = (x + v) + w;
        if (fabs(s_out[i]) < STATE_FLUSH) s_out[i] = 0.0;
        finite &= isfinite(s_out[i]) != 0;
    }
    return !finite;
}

void contact_Q(const PlateModel *m, const double s[6], const double h[4], const double dh[4],
               double Q[4])
{
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    for (int j = 0; j < 4; j++) {   /* plate_outputs' Q_j */
        const double wj = m->G[0][j] * s[0] + m->G[1][j] * s[1] + m->G[2][j] * s[2];
        const double dwj = m->G[0][j] * s[3] + m->G[1][j] * s[4] + m->G[2][j] * s[5];
        Q[j] = m->Q0[j] + -(k[j] * (wj - h[j]) + b[j] * (dwj - dh[j]));
    }
}

static void set_derivative(const PlateModel *m, const ContactSet *st, const double s[6],
                           const double h[4], const double dh[4], double sd[6])
{
    double Fk[3], Fb[3], F[3];
    gen_force(m, st->kc, h, Fk);
    gen_force(m, st->bc, dh, Fb);
    for (int a = 0; a < 3; a++) F[a] = Fk[a] + Fb[a] + st->f[a];
    for (int i = 0; i < 6; i++) {
        double x = 0.0;
        for (int c = 0; c < 6; c++) x += st->A[i][c] * s[c];
        if (i >= 3)
            for (int a = 0; a < 3; a++) x += m->Minv[i - 3][a] * F[a];
        sd[i] = x;
    }
}

/* dQ_j/dt along set st's flow (the input's rate held) */
static void contact_dQ(const PlateModel *m, const ContactSet *st, const double s[6],
                       const double h[4], const double dh[4], double g[4])
{
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    double sd[6];
    set_derivative(m, st, s, h, dh, sd);
    for (int j = 0; j < 4; j++) {
        const double vj = m->G[0][j] * sd[0] + m->G[1][j] * sd[1] + m->G[2][j] * sd[2];
        const double aj = m->G[0][j] * sd[3] + m->G[1][j] * sd[4] + m->G[2][j] * sd[5];
        g[j] = -k[j] * (vj - dh[j]) - b[j] * aj;
    }
}

void contact_rates(const PlateModel *m, ContactSets *cs, const int closed[4], const double s[6],
                   const double h[4], const double dh[4], double dQ[4])
{
    contact_dQ(m, get_set(m, cs, contact_index(closed)), s, h, dh, dQ);
}

void contact_derivatives(const PlateModel *m, ContactSets *cs, const int closed[4],
                         const double s[6], const double h[4], const double dh[4], double sd[6])
{
    int i = contact_index(closed);
    if (i == CONTACT_ALL_CLOSED) {
        plate_derivatives(m, s, h, dh, sd);   /* the linear model, bit for bit */
        return;
    }
    set_derivative(m, get_set(m, cs, i), s, h, dh, sd);
}

void contact_outputs(const PlateModel *m, const int closed[4], double y[N_OUT], double F[4])
{
    int all = 1;
    for (int j = 0; j < 4; j++) {
        F[j] = closed[j] ? y[OUT_Q1 + j] : 0.0;
        all &= closed[j] != 0;
    }
    if (all) return;
    /* M qdd = G F - m g e1 (the forces transmitted; the linear outputs elsewhere) */
    double force[3], qdd[3];
    for (int a = 0; a < 3; a++) {
        double s = 0.0;
        for (int j = 0; j < 4; j++) s += F[j] * m->G[a][j];
        force[a] = s;
    }
    force[0] -= m->p[PAR_m] * m->p[PAR_g];
    for (int i = 0; i < 3; i++)
        qdd[i] = m->Minv[i][0] * force[0] + m->Minv[i][1] * force[1] + m->Minv[i][2] * force[2];
    for (int i = 0; i < 3; i++) y[OUT_ddw + i] = qdd[i];
    for (int j = 0; j < 4; j++)
        y[OUT_ddw1 + j] = m->G[0][j] * qdd[0] + m->G[1][j] * qdd[1] + m->G[2][j] * qdd[2];
    y[OUT_ddwA] = m->gA[0] * qdd[0] + m->gA[1] * qdd[1] + m->gA[2] * qdd[2];
}

static void toggle(ContactState *c, int j, double t, ContactEventSink sink, void *ctx)
{
    c->closed[j] = !c->closed[j];
    if (!c->closed[j]) c->n_liftoff[j] += 1.0;
    if (sink) sink(ctx, t, j, c->closed[j]);
}

void contact_apply(const PlateModel *m, const ContactSets *cs, ContactState *c, double s[6],
                   double h_end[4], const double h[4], const double dh[4], double t,
                   ContactEventSink sink, void *ctx)
{
    double he[4], sp[6], Q[4];
    for (int j = 0; j < 4; j++) he[j] = h[j] - h_end[j] < 0 ? h[j] : h_end[j];   /* J_j < 0: none */
    plate_post_jump(m, s, he, h, sp);
    memcpy(s, sp, sizeof sp);
    memcpy(h_end, h, 4 * sizeof(double));
    contact_Q(m, s, h, dh, Q);
    for (int j = 0; j < 4; j++)
        if ((c->closed[j] && Q[j] < -cs->tol) || (!c->closed[j] && Q[j] > cs->tol))
            toggle(c, j, t, sink, ctx);
}

/* ---- event location on the exact in-set solution -------------------------------------------- */

#define RUN_MEMO 64            /* states kept per run: more than one Brent search evaluates */
typedef struct {   /* a ring of the states computed last (not cleared: n counts the valid ones) */
    int n, next;
    double x[RUN_MEMO], s[RUN_MEMO][6];
} Memo;

typedef struct {   /* the exact solution of one set from (s0, u0) at the run's start */
    const PlateModel *m;
    const ContactSet *st;
    const double *s0, *u0, *du;
    int e;
    double sigma;
    int fail;
    int which;                   /* root_fn: 0 Q_e, 1 dQ_e/dt */
    long *work;                  /* the step's work so far (sample intervals) */
    Memo *memo;                  /* the states computed last */
} Run;

/* The state at x of the run. The supports that cross in one interval are searched one after
 * the other on the same solution, and supports alike (a plate dropped level: all four; an open
 * set's interval of the whole rest) repeat the same Brent iterates: a state computed at x is
 * kept and given again (the same exponential, the same bits), not recomputed. */
static int state_at(Run *r, double x, double s[6])
{
    if (x == 0.0) {
        memcpy(s, r->s0, 6 * sizeof(double));
        return 0;
    }
    Memo *mo = r->memo;
    for (int i = 0; i < mo->n; i++)
        if (mo->x[i] == x) {
            memcpy(s, mo->s[i], 6 * sizeof(double));
            return 0;
        }
    PlateDiscretisation d;
    if (discretise(r->m, r->st, x, &d, r->work) || advance(r->m, r->st, &d, r->s0, r->u0, r->du, s)) {
        r->fail = 1;
        return 1;
    }
    mo->x[mo->next] = x;
    memcpy(mo->s[mo->next], s, 6 * sizeof(double));
    mo->next = (mo->next + 1) % RUN_MEMO;
    if (mo->n < RUN_MEMO) mo->n++;
    return 0;
}

static void inputs_at(const Run *r, double x, double u[4])
{
    for (int j = 0; j < 4; j++) u[j] = r->u0[j] + r->du[j] * x;
}

/* sigma_e Q_e (which = 0) or sigma_e dQ_e/dt (which = 1) at x */
static double fval(Run *r, double x, int which)
{
    double s[6], u[4], v[4];
    if (state_at(r, x, s)) return 0.0;
    inputs_at(r, x, u);
    if (which) contact_dQ(r->m, r->st, s, u, r->du, v);
    else contact_Q(r->m, s, u, r->du, v);
    return r->sigma * v[r->e];
}

/* fval for root_brent: which = Run.which */
static double root_fn(void *ctx, double x)
{
    Run *r = (Run *)ctx;
    return fval(r, x, r->which);
}

/* the supports that cross inside the sample interval [a, b] (Q, g: sigma Q_j and its rate at
 * a and b): roots[j] the far side of support j's zero, INFINITY where none; -1 failure, 0 none,
 * 1 some */
static int interval_roots(Run *run, const double sigma[4], double tol, double a, double b,
                          const double Qa[4], const double ga[4], const double Qb[4],
                          const double gb[4], const double last_ok[4], double roots[4])
{
    int any = 0, quiet = 1;
    for (int j = 0; j < 4; j++) {
        roots[j] = INFINITY;
        int dip = ga[j] < 0 && gb[j] > 0;
        double low = dip ? fmax(Qa[j] + 2 * (b - a) * ga[j], Qb[j] - 2 * (b - a) * gb[j])
                         : fmin(Qa[j], Qb[j]);
        if (!(low > -tol && Qa[j] >= 0 && Qb[j] >= 0)) quiet = 0;
    }
    if (quiet) return 0;
    double t_first = INFINITY;   /* the earliest root so far */
    for (int j = 0; j < 4; j++) {
        run->e = j;
        run->sigma = sigma[j];
        double x_bad = -1.0, f_bad = 0.0;
        if (Qb[j] < -tol) {
            x_bad = b;
            f_bad = Qb[j];
        } else if (ga[j] < 0 && gb[j] > 0 && Qa[j] > -tol) {
            run->which = 1;
            double xm = root_brent(root_fn, run, &run->fail, a, b, ga[j], gb[j]);
            run->which = 0;
            double fm = fval(run, xm, 0);
            if (run->fail) return -1;
            if (fm < -tol) { x_bad = xm; f_bad = fm; }
        }
        if (x_bad >= 0) {
            const double l = last_ok[j], t_c = t_first + SIMULTANEOUS;
            double fl = 0.0, l0 = l;
            if (l < 0 && Qa[j] > -tol && ga[j] > 0 && gb[j] < 0) {
                /* below 0 since the start only by less than the gate (a support switched at
                 * the run's start: its own event's rounding), then a maximum: the zero the
                 * crossing counts from is after it, not the start (else one step and two half
                 * steps counted a lift-off apart: a landing and lift-off again at the event) */
                run->which = 1;
                const double xM = root_brent(root_fn, run, &run->fail, a, b, ga[j], gb[j]);
                run->which = 0;
                fl = fval(run, xM, 0);
                if (run->fail) return -1;
                if (fl >= 0) l0 = xM;
            }
            if (l0 < 0) roots[j] = 0.0;   /* past zero since the start */
            else if (l0 != l) {
                roots[j] = root_far(root_fn, run, &run->fail, l0, x_bad, fl, f_bad);
                if (run->fail) return -1;
            }
            else if (l == a && l < t_c && t_c < x_bad && fval(run, t_c, 0) > 0) {
                /* within one sample interval (at most one extremum) the zero is unique: still
                 * above it after the earliest root, this support is not among those that
                 * switch there (take_event), and its Brent search is spared */
                if (run->fail) return -1;
                roots[j] = x_bad;
            } else {
                roots[j] = root_far(root_fn, run, &run->fail, l, x_bad, fval(run, l, 0), f_bad);
                if (run->fail) return -1;
            }
            t_first = fmin(t_first, roots[j]);
            any = 1;
        }
    }
    return any;
}

/* the first of the roots and those within SIMULTANEOUS of it: the event's time, who, state */
static int take_event(Run *run, const double roots[4], double *x_ev, double s_ev[6], int *who)
{
    double t_first = INFINITY, t = -INFINITY;
    for (int j = 0; j < 4; j++) t_first = fmin(t_first, roots[j]);
    *who = 0;
    for (int j = 0; j < 4; j++)
        if (roots[j] <= t_first + SIMULTANEOUS) { *who |= 1 << j; t = fmax(t, roots[j]); }
    *x_ev = t;
    run->e = 0;
    if (state_at(run, t, s_ev)) return -1;
    return 1;
}

/* sigma Q and sigma dQ/dt at a state s with inputs u */
static void signed_Q(const PlateModel *m, const ContactSet *st, const double sigma[4],
                     const double s[6], const double u[4], const double du[4], double Q[4],
                     double g[4])
{
    contact_Q(m, s, u, du, Q);
    contact_dQ(m, st, s, u, du, g);
    for (int j = 0; j < 4; j++) {
        Q[j] *= sigma[j];
        g[j] *= sigma[j];
    }
}

/* the state at L with no event: one exact step from s0 (the linear step itself in the closed
 * set for the step's first part) */
static int rest_in_one(const PlateModel *m, ContactSets *cs, int idx, const ContactSet *st,
                       const double s0[6], const double u0[4], const double du[4], double L,
                       int first, const PlateDiscretisation *d_dt, long *work, double s_end[6])
{
    if (first) {
        const PlateDiscretisation *d = cached(m, cs, idx, L, d_dt, work);
        return !d || advance(m, st, d, s0, u0, du, s_end);
    }
    PlateDiscretisation fresh;
    return discretise(m, st, L, &fresh, work) || advance(m, st, &fresh, s0, u0, du, s_end);
}

/* A long rest of the step (more than LONG_SAMPLES sample intervals): the bound of the exact
 * solution (la_quiet, linalg.h) proves stretches of it free of events, crossed in one exact
 * step each; where it cannot (a transient, an approaching zero, a set whose closed supports
 * do not hold all three DOF) the scan samples at h_sample as for a short step, for at most
 * LONG_SAMPLES intervals, then the rest at (rest) / LONG_SAMPLES: the cost of a step is bounded
 * whatever its length. */
#define LONG_SAMPLES 4096
static int next_event_long(const PlateModel *m, ContactSets *cs, int idx, const ContactSet *st,
                           const double sigma[4], const double s0[6], const double u0[4],
                           const double du[4], double L, int first,
                           const PlateDiscretisation *d_dt, long *work, double *x_ev,
                           double s_ev[6], int *who, double s_end[6])
{
    const double tol = cs->tol;
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    /* the bound: the set's K, B (the linear model's in the closed set), its force, every Q_j */
    double K[3][3], B[3][3], F0[3], F1[3], Fk[3], Fb[3], e[4], f[4], lq[4][3], lv[4][3];
    if (idx == CONTACT_ALL_CLOSED) {
        memcpy(K, m->K, sizeof K);
        memcpy(B, m->B, sizeof B);
    } else {
        support_sum(m->G, st->kc, K);
        support_sum(m->G, st->bc, B);
    }
    gen_force(m, st->kc, u0, Fk);
    gen_force(m, st->bc, du, Fb);
    gen_force(m, st->kc, du, F1);
    for (int a = 0; a < 3; a++) F0[a] = Fk[a] + Fb[a] + st->f[a];
    for (int j = 0; j < 4; j++) {   /* contact_Q: Q0 + k h + b dh - k g.q - b g.qd */
        e[j] = m->Q0[j] + k[j] * u0[j] + b[j] * du[j];
        f[j] = k[j] * du[j];
        for (int a = 0; a < 3; a++) {
            lq[j][a] = -k[j] * m->G[a][j];
            lv[j][a] = -b[j] * m->G[a][j];
        }
    }
    LaQuiet qb;
    double Minv[9];   /* flat, as la_quiet_init reads it */
    for (int a = 0; a < 9; a++) Minv[a] = m->Minv[a / 3][a % 3];
    const int bounded = la_quiet_init(&qb, 3, Minv, &K[0][0], &B[0][0], F0, F1, 4, e, f,
                                      &lq[0][0], &lv[0][0], sigma);
    double hs = st->h_sample;
    const PlateDiscretisation *d_hs;
    PlateDiscretisation own;
    if (first) d_hs = cached(m, cs, idx, hs, d_dt, work);
    else d_hs = discretise(m, st, hs, &own, work) ? NULL : &own;
    if (!d_hs) return -1;
    double sa[6], sb[6], ua[4], ub[4], Qa[4], ga[4], Qb[4], gb[4], last_ok[4], roots[4];
    memcpy(sa, s0, sizeof sa);
    memcpy(ua, u0, sizeof ua);
    signed_Q(m, st, sigma, sa, ua, du, Qa, ga);
    for (int j = 0; j < 4; j++) last_ok[j] = Qa[j] >= 0 ? 0.0 : -1.0;
    Memo memo;
    memo.n = memo.next = 0;
    Run run = {m, st, s0, u0, du, 0, 1.0, 0, 0, work, &memo};
    double a = 0.0;
    for (int n = 0; a < L; n++) {
        if (n == LONG_SAMPLES) {   /* the bound did not tell for long: coarser from here */
            hs = fmax(hs, (L - a) / LONG_SAMPLES);
            if (discretise(m, st, hs, &own, work)) return -1;
            d_hs = &own;
        }
        const double J = bounded ? la_quiet_length(&qb, sa, a) : 0.0;
        const int jump = J >= 2 * hs;
        const double bnd = jump ? (J >= L - a ? L : a + J) : (hs >= L - a ? L : a + hs);
        if (jump && bnd == L) break;   /* no event up to L */
        const double len = bnd - a;
        PlateDiscretisation fresh;
        const PlateDiscretisation *d = d_hs;
        /* a sample interval is one of length hs, also where a + hs - a differs from hs by the
         * rounding of a (as a short step's intervals): one exponential for all of them, not
         * one per interval (a 12 x 12 exponential each made a long scan cost seconds) */
        if (jump || bnd == L) {
            if (discretise(m, st, len, &fresh, work)) return -1;
            d = &fresh;
        }
        if (++*work > CONTACT_MAX_WORK) return -2;
        if (advance(m, st, d, sa, ua, du, sb)) return -1;
        for (int j = 0; j < 4; j++) ub[j] = u0[j] + du[j] * bnd;
        signed_Q(m, st, sigma, sb, ub, du, Qb, gb);
        if (!jump) {   /* the scan's test, as a short step's */
            int r = interval_roots(&run, sigma, tol, a, bnd, Qa, ga, Qb, gb, last_ok, roots);
            if (r < 0) return -1;
            if (r > 0) return take_event(&run, roots, x_ev, s_ev, who);
        }
        for (int j = 0; j < 4; j++) {
            if (Qb[j] >= 0) last_ok[j] = bnd;
            Qa[j] = Qb[j];
            ga[j] = gb[j];
        }
        memcpy(sa, sb, sizeof sa);
        memcpy(ua, ub, sizeof ua);
        a = bnd;
    }
    return rest_in_one(m, cs, idx, st, s0, u0, du, L, first, d_dt, work, s_end) ? -1 : 0;
}

/* the first event of set `idx` from s0 (input u0 + du x) within [0, L]: its time x_ev, the state
 * there and the supports switching (who bits); 0 none, 1 found, -1 failure, -2 the step's work
 * (*work, in sample intervals) past CONTACT_MAX_WORK */
static int next_event(const PlateModel *m, ContactSets *cs, int idx, const ContactState *c,
                      const double s0[6], const double u0[4], const double du[4], double L,
                      int first, const PlateDiscretisation *d_dt, long *work, double *x_ev,
                      double s_ev[6], int *who, double s_end[6])
{
    const ContactSet *st = get_set(m, cs, idx);
    const double tol = cs->tol;
    double sigma[4];
    for (int j = 0; j < 4; j++) sigma[j] = c->closed[j] ? 1.0 : -1.0;
    int nsub = 1;
    if (isfinite(st->h_sample)) {
        double q = ceil(L / st->h_sample);
        if (q > LONG_SAMPLES)
            return next_event_long(m, cs, idx, st, sigma, s0, u0, du, L, first, d_dt, work,
                                   x_ev, s_ev, who, s_end);
        nsub = q > 1 ? (int)q : 1;
    }
    const double hs = L / nsub;
    double sa[6], sb[6], ua[4], ub[4], Qa[4], ga[4], Qb[4], gb[4], roots[4];
    double last_ok[4];     /* last x where sigma Q >= 0; -1: none */
    memcpy(sa, s0, sizeof sa);
    memcpy(ua, u0, sizeof ua);
    signed_Q(m, st, sigma, sa, ua, du, Qa, ga);
    for (int j = 0; j < 4; j++) last_ok[j] = Qa[j] >= 0 ? 0.0 : -1.0;
    Memo memo;
    memo.n = memo.next = 0;
    Run run = {m, st, s0, u0, du, 0, 1.0, 0, 0, work, &memo};
    /* every interval by the one length hs (the last one's b - a differs from it by rounding
     * only): a set's cache then holds hs and the step's dt, nothing else; after an event (not
     * first) one exponential for hs, computed once */
    const double len = nsub == 1 ? L : hs;
    const PlateDiscretisation *d;
    PlateDiscretisation fresh;
    if (first) d = cached(m, cs, idx, len, d_dt, work);
    else d = discretise(m, st, len, &fresh, work) ? NULL : &fresh;
    if (!d) return -1;
    double a = 0.0;
    for (int i = 0; i < nsub; i++) {
        const double b = i == nsub - 1 ? L : (i + 1) * hs;
        if (++*work > CONTACT_MAX_WORK) return -2;
        if (advance(m, st, d, sa, ua, du, sb)) return -1;
        for (int j = 0; j < 4; j++) ub[j] = u0[j] + du[j] * b;
        signed_Q(m, st, sigma, sb, ub, du, Qb, gb);
        int r = interval_roots(&run, sigma, tol, a, b, Qa, ga, Qb, gb, last_ok, roots);
        if (r < 0) return -1;
        if (r > 0) return take_event(&run, roots, x_ev, s_ev, who);
        for (int j = 0; j < 4; j++) {
            if (Qb[j] >= 0) last_ok[j] = b;
            Qa[j] = Qb[j];
            ga[j] = gb[j];
        }
        memcpy(sa, sb, sizeof sa);
        memcpy(ua, ub, sizeof ua);
        a = b;
    }
    if (nsub == 1) {   /* the whole rest in one exact step */
        memcpy(s_end, sb, sizeof sb);
        return 0;
    }
    return rest_in_one(m, cs, idx, st, s0, u0, du, L, first, d_dt, work, s_end) ? -1 : 0;
}

int contact_step(const PlateModel *m, ContactSets *cs, const PlateDiscretisation *d_dt,
                 ContactState *c, double s[6], double h_end[4], const double h[4],
                 const double dh[4], double t, double dt, ContactEventSink sink, void *ctx)
{
    ContactState cn = *c;
    double sc[6], u[4], tau = 0.0;
    int n_events = 0;
    long work = 0;
    memcpy(sc, s, sizeof sc);
    for (;;) {
        int idx = contact_index(cn.closed), first = tau == 0.0, who = 0;
        if (!first && !(dt - tau > 0)) break;   /* an event at the step's end */
        double x_ev = 0.0, s_ev[6], s_end[6];
        for (int j = 0; j < 4; j++) u[j] = first ? h[j] : h[j] + dh[j] * tau;
        int r = next_event(m, cs, idx, &cn, sc, u, dh, dt - tau, first, d_dt, &work, &x_ev, s_ev,
                           &who, s_end);
        if (r == -2) return 4;
        if (r < 0) return 3;
        if (r == 0) {
            for (int j = 0; j < 4; j++)
                if (!cn.closed[j]) cn.t_flight[j] += dt - tau;
            memcpy(sc, s_end, sizeof sc);
            break;
        }
        for (int j = 0; j < 4; j++)
            if (!cn.closed[j]) cn.t_flight[j] += x_ev;
        tau += x_ev;
        memcpy(sc, s_ev, sizeof sc);
        for (int j = 0; j < 4; j++)
            if (who & (1 << j)) {
                toggle(&cn, j, t + tau, sink, ctx);
                n_events++;
            }
        if (n_events > CONTACT_MAX_EVENTS) return 2;
        if (work > CONTACT_MAX_WORK) return 4;   /* the events' searches (Brent) since */
    }
    double he[4];
    int finite = 1;
    for (int j = 0; j < 6; j++) finite &= isfinite(sc[j]) != 0;
    for (int j = 0; j < 4; j++) {
        he[j] = h[j] + dh[j] * dt;
        finite &= isfinite(he[j]) != 0;
    }
    if (!finite) return 1;
    memcpy(s, sc, sizeof sc);
    memcpy(h_end, he, sizeof he);
    *c = cn;
    return 0;
}

double contact_acc_partial(const PlateModel *m, const int closed[4], const double r[3],
                           int state_k, int in_j, int rate)
{
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    double d[3];   /* d qdd / d known */
    for (int a = 0; a < 3; a++) {
        double s = 0.0;
        if (in_j >= 0) {   /* Minv g_j (k_j or b_j) for a closed support */
            if (closed[in_j])
                for (int c = 0; c < 3; c++) s += m->Minv[a][c] * (m->G[c][in_j] * (rate ? b[in_j] : k[in_j]));
        } else {           /* -Minv (K or B of the closed supports), column of the state */
            int pos = state_k < 3, col = pos ? state_k : state_k - 3;
            for (int c = 0; c < 3; c++) {
                double kk = 0.0;
                for (int j = 0; j < 4; j++)
                    if (closed[j]) kk += (pos ? k[j] : b[j]) * (m->G[c][j] * m->G[col][j]);
                s -= m->Minv[a][c] * kk;
            }
        }
        d[a] = s;
    }
    return r[0] * d[0] + r[1] * d[1] + r[2] * d[2];
}
