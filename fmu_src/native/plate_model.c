/* plate_model.c: the 3-DOF plate of plate3dof in C (see plate_model.h).
 *
 * Every formula mirrors the library term by term and in the same summation order where that
 * decides exact zeros: K and B are summed support by support, the step works with the
 * generalised force F = G Phi (plate3dof.stepper), so a symmetric plate under symmetric input
 * keeps roll and pitch exactly 0, as in Python. C11, no globals, no heap, libm only.
 */
#include "plate_model.h"
#include "linalg.h"
#include "pyrepr.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add: the same bits on every target */
#endif

#ifndef CARRYING_FRACTION      /* config.h defines it from plate3dof.params.CARRYING_FRACTION */
#define CARRYING_FRACTION 1e-9
#endif
#ifndef FLAT_TRIANGLE          /* config.h defines it from plate3dof.params.FLAT_TRIANGLE */
#define FLAT_TRIANGLE 1e-9
#endif
#ifndef FREQUENCY_SPAN         /* config.h defines it from plate3dof.params.FREQUENCY_SPAN */
#define FREQUENCY_SPAN 1e6
#endif
#define TWO_PI 6.283185307179586   /* 2 * math.pi */
#ifndef STATE_FLUSH
#define STATE_FLUSH 1e-250     /* plate_step: smaller state components are set to 0 */
#endif

/* py_repr (Python's repr of a float, for the messages): pyrepr.c, shared with the wheelset. */

/* "(a, b, c, d)" as Python prints a tuple of floats */
static void py_tuple4(const double v[4], char *out, size_t len)
{
    char r[4][32];
    for (int j = 0; j < 4; j++) py_repr(v[j], r[j], sizeof r[j]);
    snprintf(out, len, "(%s, %s, %s, %s)", r[0], r[1], r[2], r[3]);
}

static int fail(char *msg, size_t len, const char *name, const char *value, const char *rule)
{
    if (msg && len) snprintf(msg, len, "parameter %s = %s breaks the rule: %s", name, value, rule);
    return 1;
}

static int fail_x(char *msg, size_t len, const char *name, double x, const char *rule)
{
    char v[32];
    py_repr(x, v, sizeof v);
    return fail(msg, len, name, v, rule);
}

/* Small dense linear algebra and the matrix exponential: linalg.c (shared with the wheelset). */

/* 3x3 solve K x = b (LU with partial pivoting) */
static void solve3(const double K[3][3], const double b[3], double x[3])
{
    LaMat A, B;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) A[i][j] = K[i][j];
        B[i][0] = b[i];
    }
    la_lu_solve(3, A, 1, B);
    for (int i = 0; i < 3; i++) x[i] = B[i][0];
}

/* Eigenvalues of a symmetric 3x3 matrix, ascending, by cyclic Jacobi rotations (A is
 * destroyed). Scaled by a power of 2 first (exact), as LAPACK's dsyevd scales. Each rotation
 * zeroes one off-diagonal entry; a pair counts as converged once |a_pq| <= 1e-18 sqrt(|a_pp|
 * |a_qq|), which keeps the small eigenvalues of a graded matrix (m = 1e-30: entries 1e34 and 1)
 * to their relative accuracy, not just to eps times the largest. */
static void sym_eigenvalues3(double A[3][3], double lam[3])
{
    double big = 0.0;
    for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) if (fabs(A[i][j]) > big) big = fabs(A[i][j]);
    int e = 0;
    if (big > 0) frexp(big, &e);
    for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) A[i][j] = ldexp(A[i][j], -e);
    for (int sweep = 0; sweep < 30; sweep++) {
        int rotated = 0;
        for (int p = 0; p < 2; p++)
            for (int q = p + 1; q < 3; q++) {
                double apq = A[p][q];
                if (apq == 0.0 || fabs(apq) <= 1e-18 * sqrt(fabs(A[p][p])) * sqrt(fabs(A[q][q])))
                    continue;
                rotated = 1;
                double theta = (A[q][q] - A[p][p]) / (2.0 * apq);
                double t = fabs(theta) > 1e150 ? 0.5 / theta
                         : copysign(1.0, theta) / (fabs(theta) + sqrt(1.0 + theta * theta));
                double c = 1.0 / sqrt(1.0 + t * t), sn = c * t;
                A[p][p] -= t * apq;
                A[q][q] += t * apq;
                A[p][q] = A[q][p] = 0.0;
                int r = 3 - p - q;   /* the third index */
                double arp = A[r][p], arq = A[r][q];
                A[r][p] = A[p][r] = c * arp - sn * arq;
                A[r][q] = A[q][r] = sn * arp + c * arq;
            }
        if (!rotated) break;
    }
    for (int i = 0; i < 3; i++) lam[i] = ldexp(A[i][i], e);
    for (int i = 0; i < 2; i++)          /* sort ascending */
        for (int j = 0; j < 2 - i; j++)
            if (lam[j] > lam[j + 1]) { double t = lam[j]; lam[j] = lam[j + 1]; lam[j + 1] = t; }
}

/* sum_j c_j g_j g_j^T support by support: exactly symmetric, exact zeros where terms cancel */
static void support_sum(double G[3][4], const double *c, double S[3][3])
{
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            double s = 0.0;
            for (int j = 0; j < 4; j++) s += c[j] * (G[a][j] * G[b][j]);
            S[a][b] = s;
        }
}

/* ---------------------------------------------------------------------------------------
 * Validation: plate3dof.params.validate, same order, same text.
 * --------------------------------------------------------------------------------------- */
static const char *const PAR_NAME[N_PAR] = {
    "m", "Jx", "Jy", "Dxy", "ex", "ey", "lx1", "lx2", "lx3", "lx4", "ly1", "ly2", "ly3", "ly4",
    "k1", "k2", "k3", "k4", "b1", "b2", "b3", "b4", "g"};

static void support_points(const double p[N_PAR], double X[4], double Y[4])
{
    static const double sx[4] = {1.0, -1.0, -1.0, 1.0}, sy[4] = {1.0, 1.0, -1.0, -1.0};
    for (int j = 0; j < 4; j++) {
        X[j] = p[PAR_lx1 + j] * sx[j];
        Y[j] = p[PAR_ly1 + j] * sy[j];
    }
}

/* plate3dof.params._spans_plane: supports a, b, c not on one line, scale-free:
 * 2 * area > FLAT_TRIANGLE * (longest side)^2 */
static int spans_plane(const double X[4], const double Y[4], int a, int b, int c)
{
    double u0 = X[b] - X[a], u1 = Y[b] - Y[a], v0 = X[c] - X[a], v1 = Y[c] - Y[a];
    double w0 = X[c] - X[b], w1 = Y[c] - Y[b];
    double twice_area = fabs(u0 * v1 - u1 * v0);
    double longest = u0 * u0 + u1 * u1, vv = v0 * v0 + v1 * v1, ww = w0 * w0 + w1 * w1;
    if (vv > longest) longest = vv;     /* Python's max(): the first of equals, no fmax */
    if (ww > longest) longest = ww;
    return twice_area > FLAT_TRIANGLE * longest;
}

/* plate3dof.params.natural_frequencies [Hz], ascending: the eigenvalues of C = L^-1 K L^-T,
 * M = L L^T, in the library's steps (K support by support, L by its closed form, C = (Li K)
 * Li^T symmetrised); a Cholesky that fails or a non-finite C gives inf, as there. */
static void natural_frequencies(const double p[N_PAR], double f[3])
{
    double X[4], Y[4], G[3][4], K[3][3], Li[3][3] = {{0}}, T[3][3], S[3][3], lam[3];
    support_points(p, X, Y);
    for (int j = 0; j < 4; j++) {
        G[0][j] = 1.0;
        G[1][j] = -(Y[j] - p[PAR_ey]);
        G[2][j] = X[j] - p[PAR_ex];
    }
    support_sum(G, p + PAR_k1, K);
    f[0] = f[1] = f[2] = INFINITY;
    double L00 = sqrt(p[PAR_m]), L11 = sqrt(p[PAR_Jx]), L21 = -p[PAR_Dxy] / L11;
    double d = p[PAR_Jy] - L21 * L21;
    if (!(d > 0)) return;                 /* numpy's cholesky raises: not positive definite */
    double L22 = sqrt(d);
    Li[0][0] = 1.0 / L00;
    Li[1][1] = 1.0 / L11;
    Li[2][1] = -(L21 / L11) / L22;        /* inv(L) by LU, as numpy solves L X = I */
    Li[2][2] = 1.0 / L22;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double s = 0.0;
            for (int k = 0; k < 3; k++) s += Li[i][k] * K[k][j];
            T[i][j] = s;
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double s = 0.0;
            for (int k = 0; k < 3; k++) s += T[i][k] * Li[j][k];
            S[i][j] = s;
        }
    double A[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            A[i][j] = (S[i][j] + S[j][i]) / 2;
            if (!isfinite(A[i][j])) return;
        }
    sym_eigenvalues3(A, lam);
    for (int i = 0; i < 3; i++) f[i] = sqrt(lam[i] > 0 ? lam[i] : 0.0) / TWO_PI;
}

int plate_validate(const double p[N_PAR], double xA, double yA, char *msg, size_t len)
{
    char rule[320], v[320];
    for (int i = 0; i < N_PAR; i++)
        if (!isfinite(p[i])) return fail_x(msg, len, PAR_NAME[i], p[i], "must be finite");
    for (int i = PAR_m; i <= PAR_Jy; i++)
        if (p[i] <= 0) {
            snprintf(rule, sizeof rule, "%s > 0 (mass matrix positive definite)", PAR_NAME[i]);
            return fail_x(msg, len, PAR_NAME[i], p[i], rule);
        }
    double JxJy = p[PAR_Jx] * p[PAR_Jy];
    if (JxJy <= p[PAR_Dxy] * p[PAR_Dxy]) {
        char jj[32];   /* a repr fits in 32: sized so that gcc sees the rule cannot truncate */
        py_repr(JxJy, jj, sizeof jj);
        snprintf(rule, sizeof rule, "Jx*Jy > Dxy^2 (mass matrix positive definite; Jx*Jy = %s)", jj);
        return fail_x(msg, len, "Dxy", p[PAR_Dxy], rule);
    }
    for (int j = 0; j < 4; j++) {
        const int lx = PAR_lx1 + j, ly = PAR_ly1 + j, k = PAR_k1 + j, b = PAR_b1 + j;
        if (p[lx] <= 0) {
            snprintf(rule, sizeof rule, "%s > 0 (support distances are positive lengths)", PAR_NAME[lx]);
            return fail_x(msg, len, PAR_NAME[lx], p[lx], rule);
        }
        if (p[ly] <= 0) {
            snprintf(rule, sizeof rule, "%s > 0 (support distances are positive lengths)", PAR_NAME[ly]);
            return fail_x(msg, len, PAR_NAME[ly], p[ly], rule);
        }
        if (p[k] < 0) {
            snprintf(rule, sizeof rule, "%s >= 0", PAR_NAME[k]);
            return fail_x(msg, len, PAR_NAME[k], p[k], rule);
        }
        if (p[b] < 0) {
            snprintf(rule, sizeof rule, "%s >= 0", PAR_NAME[b]);
            return fail_x(msg, len, PAR_NAME[b], p[b], rule);
        }
    }
    if (p[PAR_g] < 0) return fail_x(msg, len, "g", p[PAR_g], "g >= 0");

    const double *k = p + PAR_k1;
    double kmax = k[0];
    for (int j = 1; j < 4; j++) if (k[j] > kmax) kmax = k[j];
    int carrying[4], nc = 0;
    for (int j = 0; j < 4; j++) if (k[j] > CARRYING_FRACTION * kmax) carrying[nc++] = j;
    if (nc < 3) {
        char frac[32];
        py_tuple4(k, v, sizeof v);
        snprintf(frac, sizeof frac, "%g", CARRYING_FRACTION);
        snprintf(rule, sizeof rule, "at least three supports need k_j > 0 (stiffness matrix K "
                 "non-singular; a k_j below %s of the largest counts as 0)", frac);
        return fail(msg, len, "k1..k4", v, rule);
    }
    double X[4], Y[4];
    support_points(p, X, Y);
    int flat = 1;
    for (int a = 0; a < nc && flat; a++)
        for (int b = a + 1; b < nc && flat; b++)
            for (int c = b + 1; c < nc && flat; c++)
                flat = !spans_plane(X, Y, carrying[a], carrying[b], carrying[c]);
    if (flat) {
        char t1[136], t2[136];   /* "(a, b, c, d)" of four 31-character reprs: 133 bytes */
        py_tuple4(p + PAR_lx1, t1, sizeof t1);
        py_tuple4(p + PAR_ly1, t2, sizeof t2);
        snprintf(v, sizeof v, "(%s, %s)", t1, t2);
        return fail(msg, len, "lx1..lx4, ly1..ly4", v, "the supports with k_j > 0 may not all lie "
                    "on one line (stiffness matrix K non-singular)");
    }
    double f[3];
    natural_frequencies(p, f);
    int finite = isfinite(f[0]) && isfinite(f[1]) && isfinite(f[2]);
    if (!(finite && f[0] > 0 && f[2] <= FREQUENCY_SPAN * f[0])) {
        char r[3][32], ratio[32];
        for (int i = 0; i < 3; i++) py_repr(f[i], r[i], sizeof r[i]);
        py_repr(finite && f[0] > 0 ? f[2] / f[0] : INFINITY, ratio, sizeof ratio);
        snprintf(v, sizeof v, "(%s, %s, %s)", r[0], r[1], r[2]);
        snprintf(rule, sizeof rule, "the natural frequencies [Hz] may span at most a factor %g "
                 "(here f3/f1 = %s): the mass or stiffness matrix is too ill-conditioned for the "
                 "model to be computed accurately", FREQUENCY_SPAN, ratio);
        return fail(msg, len, "m, Jx, Jy, Dxy, lx1..lx4, ly1..ly4, k1..k4", v, rule);
    }
    if (!isfinite(xA)) return fail_x(msg, len, "xA", xA, "must be finite");
    if (!isfinite(yA)) return fail_x(msg, len, "yA", yA, "must be finite");
    if (msg && len) msg[0] = '\0';
    return 0;
}

/* ---------------------------------------------------------------------------------------
 * The model (plate3dof.model.PlateModel) and the output map (plate3dof.outputs.OutputMap).
 * --------------------------------------------------------------------------------------- */

/* rows r0.. of C, Dh, Dr for one output block */
static void out_rows(PlateModel *m, int r0, int n, double C[][6], double Dh[][4],
                     double Dr[][4], const double *y0)
{
    for (int i = 0; i < n; i++) {
        memcpy(m->C[r0 + i], C[i], sizeof m->C[0]);
        memcpy(m->Dh[r0 + i], Dh[i], sizeof m->Dh[0]);
        memcpy(m->Dr[r0 + i], Dr[i], sizeof m->Dr[0]);
        m->y0[r0 + i] = y0 ? y0[i] : 0.0;
    }
}

static void output_map(PlateModel *m)
{
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    double pos[3][6] = {{0}}, vel[3][6] = {{0}}, Z34[3][4] = {{0}}, Z44[4][4] = {{0}};
    double acc[3][6], acc_h[3][4], acc_r[3][4];
    for (int i = 0; i < 3; i++) {
        pos[i][i] = 1.0;
        vel[i][3 + i] = 1.0;
        memcpy(acc[i], m->A[3 + i], sizeof acc[i]);
        memcpy(acc_h[i], m->Bh[3 + i], sizeof acc_h[i]);
        memcpy(acc_r[i], m->Br[3 + i], sizeof acc_r[i]);
    }
    /* G^T times a 3-row block: (G^T X)[j][c] = sum_a G[a][j] X[a][c] */
#define GT_TIMES(X, R, ncol) \
    for (int j = 0; j < 4; j++) for (int c = 0; c < (ncol); c++) { \
        double s_ = 0.0; for (int a = 0; a < 3; a++) s_ += m->G[a][j] * (X)[a][c]; (R)[j][c] = s_; }
    double wC[4][6], dwC[4][6], ddwC[4][6], ddwH[4][4], ddwR[4][4];
    GT_TIMES(pos, wC, 6)
    GT_TIMES(vel, dwC, 6)
    GT_TIMES(acc, ddwC, 6)
    GT_TIMES(acc_h, ddwH, 4)
    GT_TIMES(acc_r, ddwR, 4)
#undef GT_TIMES
    double mI4[4][4] = {{0}}, kd[4][4] = {{0}}, bd[4][4] = {{0}};
    double SC[4][6], UC[4][6], UH[4][4], UR[4][4];
    for (int j = 0; j < 4; j++) {
        mI4[j][j] = -1.0;
        kd[j][j] = k[j];
        bd[j][j] = b[j];
        for (int a = 0; a < 3; a++) {
            SC[j][a] = -k[j] * m->G[a][j];       /* -kd G^T pos - bd G^T vel */
            SC[j][3 + a] = -b[j] * m->G[a][j];
        }
        double inv_q0 = m->Q0[j] != 0 ? 1.0 / m->Q0[j] : 0.0;   /* unload 0 where Q0_j = 0 */
        for (int c = 0; c < 6; c++) UC[j][c] = -inv_q0 * SC[j][c];
        for (int c = 0; c < 4; c++) {
            UH[j][c] = -inv_q0 * kd[j][c];
            UR[j][c] = -inv_q0 * bd[j][c];
        }
    }
    const double gA[3] = {1.0, -m->yA, m->xA};
    double AC[3][6] = {{0}}, AH[3][4] = {{0}}, AR[3][4] = {{0}};
    for (int c = 0; c < 6; c++) {
        double s = 0.0;
        for (int a = 0; a < 3; a++) s += gA[a] * acc[a][c];
        AC[0][c] = gA[0] * pos[0][c] + gA[1] * pos[1][c] + gA[2] * pos[2][c];
        AC[1][c] = gA[0] * vel[0][c] + gA[1] * vel[1][c] + gA[2] * vel[2][c];
        AC[2][c] = s;
    }
    for (int c = 0; c < 4; c++) {
        double sh = 0.0, sr = 0.0;
        for (int a = 0; a < 3; a++) { sh += gA[a] * acc_h[a][c]; sr += gA[a] * acc_r[a][c]; }
        AH[2][c] = sh;
        AR[2][c] = sr;
    }
    int r = 0;
    out_rows(m, r, 3, pos, Z34, Z34, NULL); r += 3;        /* w, phi_x, phi_y */
    out_rows(m, r, 3, vel, Z34, Z34, NULL); r += 3;        /* rates */
    out_rows(m, r, 3, acc, acc_h, acc_r, NULL); r += 3;    /* accelerations */
    out_rows(m, r, 4, wC, Z44, Z44, NULL); r += 4;         /* w1..w4 */
    out_rows(m, r, 4, dwC, Z44, Z44, NULL); r += 4;        /* dw1..dw4 */
    out_rows(m, r, 4, ddwC, ddwH, ddwR, NULL); r += 4;     /* ddw1..ddw4 */
    out_rows(m, r, 4, wC, mI4, Z44, NULL); r += 4;         /* delta = w_j - h_j */
    {
        double Z46[4][6] = {{0}};
        out_rows(m, r, 4, Z46, kd, bd, NULL); r += 4;      /* Phi = k h + b dh */
    }
    out_rows(m, r, 4, SC, kd, bd, NULL); r += 4;           /* S */
    out_rows(m, r, 4, SC, kd, bd, m->Q0); r += 4;          /* Q = Q0 + S */
    out_rows(m, r, 4, UC, UH, UR, NULL); r += 4;           /* unload = -S / Q0 */
    out_rows(m, r, 3, AC, AH, AR, NULL); r += 3;           /* wA, dwA, ddwA */
    (void)r;   /* r == N_OUT: the OUTPUTS order of plate3dof.outputs */
}

/* the precomputed factors of plate_outputs */
static void output_factors(PlateModel *m)
{
    m->gA[0] = 1.0;
    m->gA[1] = -m->yA;
    m->gA[2] = m->xA;
    for (int j = 0; j < 4; j++) m->unload_gain[j] = m->Q0[j] != 0 ? -1.0 / m->Q0[j] : 0.0;
}

int plate_model_build(PlateModel *m, const double p[N_PAR], double xA, double yA,
                      char *msg, size_t len)
{
    memcpy(m->p, p, sizeof m->p);
    m->xA = xA;
    m->yA = yA;
    if (plate_validate(p, xA, yA, msg, len)) return 1;
    const double *k = p + PAR_k1, *b = p + PAR_b1;
    double X[4], Y[4];
    support_points(p, X, Y);
    for (int j = 0; j < 4; j++) {
        m->x[j] = X[j] - p[PAR_ex];
        m->y[j] = Y[j] - p[PAR_ey];
        m->G[0][j] = 1.0;
        m->G[1][j] = -m->y[j];
        m->G[2][j] = m->x[j];
    }
    memset(m->M, 0, sizeof m->M);
    m->M[0][0] = p[PAR_m];
    m->M[1][1] = p[PAR_Jx];
    m->M[1][2] = m->M[2][1] = -p[PAR_Dxy];
    m->M[2][2] = p[PAR_Jy];
    {
        LaMat A, B;
        memset(B, 0, sizeof B);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) A[i][j] = m->M[i][j];
            B[i][i] = 1.0;
        }
        la_lu_solve(3, A, 3, B);
        for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) m->Minv[i][j] = B[i][j];
    }
    support_sum(m->G, k, m->K);
    support_sum(m->G, b, m->B);
    memset(m->A, 0, sizeof m->A);
    memset(m->Bh, 0, sizeof m->Bh);
    memset(m->Br, 0, sizeof m->Br);
    for (int i = 0; i < 3; i++) {
        m->A[i][3 + i] = 1.0;
        for (int j = 0; j < 3; j++) {
            double sk = 0.0, sb = 0.0;
            for (int a = 0; a < 3; a++) {
                sk += -m->Minv[i][a] * m->K[a][j];
                sb += -m->Minv[i][a] * m->B[a][j];
            }
            m->A[3 + i][j] = sk;
            m->A[3 + i][3 + j] = sb;
        }
        for (int j = 0; j < 4; j++) {
            double sk = 0.0, sb = 0.0;
            for (int a = 0; a < 3; a++) {
                sk += m->Minv[i][a] * (m->G[a][j] * k[j]);
                sb += m->Minv[i][a] * (m->G[a][j] * b[j]);
            }
            m->Bh[3 + i][j] = sk;
            m->Br[3 + i][j] = sb;
        }
    }
    const double fg[3] = {-p[PAR_m] * p[PAR_g], 0.0, 0.0};
    solve3((const double (*)[3])m->K, fg, m->q_s);
    for (int j = 0; j < 4; j++) {
        double s = 0.0;
        for (int a = 0; a < 3; a++) s += m->G[a][j] * m->q_s[a];
        m->Q0[j] = -k[j] * s;
    }
    output_map(m);
    output_factors(m);
    /* magnitudes far outside the double range (Python accepts them too) overflow M^-1, K, A or
     * the output map, or underflow K to singular: refuse rather than compute inf/nan later */
    static const struct { const char *name; size_t off, n; } derived[] = {
        {"M^-1", offsetof(PlateModel, Minv), 9}, {"K", offsetof(PlateModel, K), 9},
        {"B", offsetof(PlateModel, B), 9}, {"A", offsetof(PlateModel, A), 36},
        {"Bh", offsetof(PlateModel, Bh), 24}, {"Br", offsetof(PlateModel, Br), 24},
        {"the static deflection q_s", offsetof(PlateModel, q_s), 3},
        {"the static loads Q0", offsetof(PlateModel, Q0), 4},
        {"the output map", offsetof(PlateModel, C), (size_t)N_OUT * 15}};
    for (size_t i = 0; i < sizeof derived / sizeof derived[0]; i++) {
        const double *v = (const double *)((const char *)m + derived[i].off);
        for (size_t k = 0; k < derived[i].n; k++)
            if (!isfinite(v[k])) {
                if (msg && len)
                    snprintf(msg, len, "parameter set gives a non-finite %s (inf or nan in double "
                             "precision): the magnitudes are too extreme", derived[i].name);
                return 2;
            }
    }
    return 0;
}

int plate_discretise(const PlateModel *m, double dt, PlateDiscretisation *d)
{
    if (!(dt > 0 && isfinite(dt))) return 1;
    return plate_discretise_system(m->A, m->Minv, dt, d, NULL) ? 2 : 0;
}

int plate_discretise_system(const double A[6][6], const double Minv[3][3], double dt,
                            PlateDiscretisation *d, int *squarings)
{
    /* augmented system (s, F, F1): sd = A s + [0; M^-1] F, dF/dt = F1, dF1/dt = 0 */
    LaMat Z, E;
    memset(Z, 0, sizeof Z);
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) Z[i][j] = A[i][j] * dt;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) Z[3 + i][6 + j] = Minv[i][j] * dt;
        Z[6 + i][9 + i] = dt;
    }
    const int sq = la_expm(12, Z, E);
    if (squarings) *squarings = sq;
    d->dt = dt;
    for (int i = 0; i < 6; i++) {
        for (int j = 0; j < 6; j++) d->Phi[i][j] = E[i][j];
        for (int j = 0; j < 3; j++) {
            d->Gamma0[i][j] = E[i][6 + j];
            d->Gamma1[i][j] = E[i][9 + j];
        }
    }
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 12; j++)
            if (!isfinite(E[i][j])) return 1;
    return 0;
}

/* ---------------------------------------------------------------------------------------
 * Stepping, outputs, the continuous model.
 * --------------------------------------------------------------------------------------- */

/* F = (G diag(c)) v, in the library's order: (G * c) @ v */
static void gen_force(const PlateModel *m, const double *c, const double v[4], double F[3])
{
    for (int a = 0; a < 3; a++) {
        double s = 0.0;
        for (int j = 0; j < 4; j++) s += (m->G[a][j] * c[j]) * v[j];
        F[a] = s;
    }
}

void plate_post_jump(const PlateModel *m, const double s[6], const double h_end[4],
                     const double h[4], double s_post[6])
{
    double J[4], F[3];
    for (int j = 0; j < 4; j++) J[j] = h[j] - h_end[j];
    gen_force(m, m->p + PAR_b1, J, F);
    for (int i = 0; i < 3; i++) {
        double dv = 0.0;
        for (int a = 0; a < 3; a++) dv += m->Minv[i][a] * F[a];
        s_post[i] = s[i];
        s_post[3 + i] = s[3 + i] + dv;
    }
}

int plate_step(const PlateModel *m, const PlateDiscretisation *d, double s[6], double h_end[4],
               const double h[4], const double dh[4])
{
    double s_new[6], h_new[4];
    int finite = 1;
    double sp[6], Fk[3], Fb[3], F0[3], F1[3];
    plate_post_jump(m, s, h_end, h, sp);
    gen_force(m, m->p + PAR_k1, h, Fk);
    gen_force(m, m->p + PAR_b1, dh, Fb);
    gen_force(m, m->p + PAR_k1, dh, F1);
    for (int a = 0; a < 3; a++) F0[a] = Fk[a] + Fb[a];
    for (int i = 0; i < 6; i++) {
        double u = 0.0, v = 0.0, w = 0.0;
        for (int c = 0; c < 6; c++) u += d->Phi[i][c] * sp[c];
        for (int a = 0; a < 3; a++) v += d->Gamma0[i][a] * F0[a];
        for (int a = 0; a < 3; a++) w += d->Gamma1[i][a] * F1[a];
        s_new[i] = (u + v) + w;
        /* a plate decaying to rest on h = 0 sinks through the subnormal numbers, whose
         * arithmetic is slow on common CPUs (measured over 1e5 steps: outputs 6.9 us instead of
         * 0.9, a step 0.62 us instead of 0.24): below STATE_FLUSH it is 0 for every purpose */
        if (fabs(s_new[i]) < STATE_FLUSH) s_new[i] = 0.0;
        finite &= isfinite(s_new[i]) != 0;
    }
    for (int j = 0; j < 4; j++) {
        h_new[j] = h[j] + dh[j] * d->dt;
        finite &= isfinite(h_new[j]) != 0;
    }
    if (!finite) return 1;
    memcpy(s, s_new, sizeof s_new);
    memcpy(h_end, h_new, sizeof h_new);
    return 0;
}

/* component i of sd = A s + Bh h + Br dh (the model-exchange derivatives; rows 3..5 are the
 * accelerations among the outputs) */
static double state_rate(const PlateModel *m, int i, const double s[6], const double h[4],
                         const double dh[4])
{
    double u = 0.0, v = 0.0, w = 0.0;
    for (int c = 0; c < 6; c++) u += m->A[i][c] * s[c];
    for (int j = 0; j < 4; j++) v += m->Bh[i][j] * h[j];
    for (int j = 0; j < 4; j++) w += m->Br[i][j] * dh[j];
    return (u + v) + w;
}

/* The outputs from their meaning rather than through the map (the map's rows, summed in
 * another order: equal to rounding, docs/native_core.md): per step about 110 products against
 * the map's 270 nonzero ones, the cost that matters once a host reads every output each step. */
int plate_outputs(const PlateModel *m, const double s[6], const double h[4], const double dh[4],
                  double y[N_OUT])
{
    const double *k = m->p + PAR_k1, *b = m->p + PAR_b1;
    double acc[3];
    for (int i = 0; i < 3; i++) acc[i] = state_rate(m, 3 + i, s, h, dh);
    for (int i = 0; i < 3; i++) {
        y[OUT_w + i] = s[i];
        y[OUT_dw + i] = s[3 + i];
        y[OUT_ddw + i] = acc[i];
    }
    for (int j = 0; j < 4; j++) {   /* support j moves as g_j . q (docs/model.md) */
        const double wj = m->G[0][j] * s[0] + m->G[1][j] * s[1] + m->G[2][j] * s[2];
        const double dwj = m->G[0][j] * s[3] + m->G[1][j] * s[4] + m->G[2][j] * s[5];
        const double Sj = -(k[j] * (wj - h[j]) + b[j] * (dwj - dh[j]));
        y[OUT_w1 + j] = wj;
        y[OUT_dw1 + j] = dwj;
        y[OUT_ddw1 + j] = m->G[0][j] * acc[0] + m->G[1][j] * acc[1] + m->G[2][j] * acc[2];
        y[OUT_delta1 + j] = wj - h[j];
        y[OUT_Phi1 + j] = k[j] * h[j] + b[j] * dh[j];
        y[OUT_S1 + j] = Sj;
        y[OUT_Q1 + j] = m->Q0[j] + Sj;
        y[OUT_unload1 + j] = m->unload_gain[j] * Sj;
    }
    const double *g = m->gA;
    y[OUT_wA] = g[0] * s[0] + g[1] * s[1] + g[2] * s[2];
    y[OUT_dwA] = g[0] * s[3] + g[1] * s[4] + g[2] * s[5];
    y[OUT_ddwA] = g[0] * acc[0] + g[1] * acc[1] + g[2] * acc[2];
    int finite = 1;
    for (int i = 0; i < N_OUT; i++) finite &= isfinite(y[i]) != 0;
    return !finite;
}

int plate_liftoff(const double y[N_OUT])
{
    for (int j = 0; j < 4; j++)
        if (y[OUT_Q1 + j] < 0) return 1;
    return 0;
}

void plate_derivatives(const PlateModel *m, const double s[6], const double h[4],
                       const double dh[4], double sd[6])
{
    for (int i = 0; i < 6; i++) sd[i] = state_rate(m, i, s, h, dh);
}

void plate_equilibrium(const PlateModel *m, const double h[4], double s[6])
{
    double F[3];
    gen_force(m, m->p + PAR_k1, h, F);
    solve3((const double (*)[3])m->K, F, s);
    s[3] = s[4] = s[5] = 0.0;
}

void plate_on_ramp(const PlateModel *m, const double h[4], const double dh[4], double s[6])
{
    double F1[3], qd[3], Fk[3], Fb[3], f[3];
    gen_force(m, m->p + PAR_k1, dh, F1);
    solve3((const double (*)[3])m->K, F1, qd);
    gen_force(m, m->p + PAR_k1, h, Fk);
    gen_force(m, m->p + PAR_b1, dh, Fb);
    for (int a = 0; a < 3; a++)
        f[a] = (Fk[a] + Fb[a]) - (m->B[a][0] * qd[0] + m->B[a][1] * qd[1] + m->B[a][2] * qd[2]);
    solve3((const double (*)[3])m->K, f, s);
    for (int i = 0; i < 3; i++) s[3 + i] = qd[i];
}

/* the largest eigenvalue of Minv X (X symmetric positive semi-definite: Minv X is similar to a
 * symmetric PSD matrix) by power iteration */
double plate_largest_eigenvalue(const double Minv[3][3], const double X[3][3])
{
    double A[3][3], v[3] = {1.0, 0.7, 0.3}, lam = 0.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            A[i][j] = 0.0;
            for (int k = 0; k < 3; k++) A[i][j] += Minv[i][k] * X[k][j];
        }
    for (int it = 0; it < 500; it++) {
        double w[3], n = 0.0;
        for (int i = 0; i < 3; i++) w[i] = A[i][0] * v[0] + A[i][1] * v[1] + A[i][2] * v[2];
        for (int i = 0; i < 3; i++) n = fmax(n, fabs(w[i]));
        if (!(n > 0)) return 0.0;
        lam = n / fmax(fmax(fabs(v[0]), fabs(v[1])), fabs(v[2]));
        for (int i = 0; i < 3; i++) v[i] = w[i] / n;
    }
    return lam;
}
