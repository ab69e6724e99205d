/* linalg.c: small dense linear algebra and the matrix exponential of the native FMUs (see
 * linalg.h). Moved unchanged from plate_model.c so that the plate and the wheelset share one
 * implementation: same code, same flags, the same bits. C11, no globals, no heap, libm only.
 */
#include "linalg.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add: the same bits on every target */
#endif


/* Solve A X = B in place (B holds X; n, nrhs <= LA_NMAX) by LU with partial pivoting of A^T
 * (LAPACK's getrs 'T' on the factors of A^T, which is what scipy.linalg.expm does with its
 * row-major arrays): the Pade denominator V - U of the plate is badly row-scaled (the
 * acceleration rows carry k/m), and pivoting among its columns keeps e^A componentwise
 * accurate where row pivoting lost a factor 6 (measured against a long-double reference).
 * A is destroyed. A zero pivot gives inf/nan, which the callers' finiteness checks catch. */
void la_lu_solve(int n, LaMat A, int nrhs, LaMat B)
{
    int piv[LA_NMAX];
    for (int i = 0; i < n; i++)          /* F = A^T in place */
        for (int j = i + 1; j < n; j++) { double t = A[i][j]; A[i][j] = A[j][i]; A[j][i] = t; }
    for (int k = 0; k < n; k++) {        /* P F = L U */
        int p = k;
        double big = fabs(A[k][k]);
        for (int i = k + 1; i < n; i++)
            if (fabs(A[i][k]) > big) { big = fabs(A[i][k]); p = i; }
        piv[k] = p;
        if (p != k)
            for (int c = 0; c < n; c++) { double t = A[k][c]; A[k][c] = A[p][c]; A[p][c] = t; }
        for (int i = k + 1; i < n; i++) {
            double l = A[i][k] / A[k][k];
            A[i][k] = l;
            if (l == 0.0) continue;
            for (int c = k + 1; c < n; c++) A[i][c] -= l * A[k][c];
        }
    }
    /* A X = B with A = U^T L^T P: U^T Y = B, L^T W = Y, X = P^T W */
    for (int c = 0; c < nrhs; c++) {
        for (int i = 0; i < n; i++) {
            double s = B[i][c];
            for (int j = 0; j < i; j++) s -= A[j][i] * B[j][c];
            B[i][c] = s / A[i][i];
        }
        for (int i = n - 1; i >= 0; i--) {
            double s = B[i][c];
            for (int j = i + 1; j < n; j++) s -= A[j][i] * B[j][c];
            B[i][c] = s;
        }
        for (int k = n - 1; k >= 0; k--)
            if (piv[k] != k) { double t = B[k][c]; B[k][c] = B[piv[k]][c]; B[piv[k]][c] = t; }
    }
}

void la_matmul(int n, LaMat X, LaMat Y, LaMat R)   /* no const: C11 cannot pass T[][] as const T[][] */
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int k = 0; k < n; k++) s += X[i][k] * Y[k][j];
            R[i][j] = s;
        }
}

/* ---------------------------------------------------------------------------------------
 * The matrix exponential: scaling and squaring with Pade approximants, the algorithm of
 * scipy.linalg.expm (Al-Mohy and Higham 2009, SIAM J. Matrix Anal. Appl. 31(3), Algorithm 3.1,
 * built on Higham 2005): degree m in {3, 5, 7, 9, 13} and the scaling 2^-s chosen from
 * d_k = ||A^k||_1^(1/k) rather than ||A||_1, with the correction ell that keeps the Pade
 * backward error below the unit roundoff; r_m = I + 2 (V - U)^-1 U. The plate's A is far from
 * normal (||A||_1 ~ k/m, its powers shrink like sqrt(k/m)): Higham 2005's norm-based choice
 * over-scaled by up to 2^6 and lost two digits in the squarings; the degree 13 where 5..9
 * suffice cost another factor 3. Norm powers are compared as n_k <= t^k (no pow/log2), so the
 * choice is the same on every platform.
 * --------------------------------------------------------------------------------------- */
static double norm1(int n, LaMat A)
{
    double norm = 0.0;
    for (int j = 0; j < n; j++) {
        double s = 0.0;
        for (int i = 0; i < n; i++) s += fabs(A[i][j]);
        if (s > norm) norm = s;
    }
    return norm;
}

/* x <= t^k and x < t^k, t^k by repeated multiplication (deterministic IEEE rounding) */
static double power(double t, int k)
{
    double p = 1.0;
    for (int i = 0; i < k; i++) p *= t;
    return p;
}

static int le_power(double x, double t, int k) { return x <= power(t, k); }
static int lt_power(double x, double t, int k) { return x < power(t, k); }

/* v = v |A| applied `times` times (v a row vector: max(v) ends as || |A|^p 1-norm || of 1^T) */
static void spin(int n, LaMat absA, double v[LA_NMAX], int times)
{
    double w[LA_NMAX];
    for (int t = 0; t < times; t++) {
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int i = 0; i < n; i++) s += v[i] * absA[i][j];
            w[j] = s;
        }
        memcpy(v, w, sizeof w);
    }
}

static double vmax(int n, const double v[LA_NMAX])
{
    double m = 0.0;
    for (int j = 0; j < n; j++) if (v[j] > m) m = v[j];
    return m;
}

/* ell(A, m) == 0 <=> || |A|^(2m+1) ||_1 / ||A||_1 <= u / |c_(2m+1)| (= coeff) */
static int ell_zero(double absnorm, double normA, double coeff)
{
    return absnorm / normA / coeff <= 1.0;
}

int la_expm(int n, LaMat A, LaMat E)
{
    /* theta_m of Higham 2005 (theta_13 replaced by 4.25 as in scipy for the s choice) and
     * u / |c_(2m+1)| of the Pade truncation error's leading term */
    static const double theta[5] = {1.495585217958292e-2, 2.539398330063230e-1,
                                    9.504178996162932e-1, 2.097847961257068e0, 4.25};
    static const double coeff[5] = {1.1191048088221578e-11, 1.1167770708198077e-06,
                                    4.9826124310493469e-01, 6.5662862500000000e+05,
                                    1.2573361865339437e+19};
    static const double b3[4] = {120., 60., 12., 1.};
    static const double b5[6] = {30240., 15120., 3360., 420., 30., 1.};
    static const double b7[8] = {17297280., 8648640., 1995840., 277200., 25200., 1512., 56., 1.};
    static const double b9[10] = {17643225600., 8821612800., 2075673600., 302702400., 30270240.,
                                  2162160., 110880., 3960., 90., 1.};
    static const double c[14] = {64764752532480000., 32382376266240000., 7771770303897600.,
                                 1187353796428800., 129060195264000., 10559470521600.,
                                 670442572800., 33522128640., 1323241920., 40840800., 960960.,
                                 16380., 182., 1.};
    LaMat absA, A2, A4, A6, A8, A10, U, V, T, P, W;
    double v[LA_NMAX];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) absA[i][j] = fabs(A[i][j]);
    for (int j = 0; j < n; j++) v[j] = 1.0;
    spin(n, absA, v, 1);
    const double normA = vmax(n, v);
    la_matmul(n, A, A, A2);
    la_matmul(n, A2, A2, A4);
    la_matmul(n, A4, A2, A6);
    const double n4 = norm1(n, A4), n6 = norm1(n, A6);
    int m = 13, s = 0;
    if (!(normA > 0.0)) {   /* A = 0: e^A = I */
        for (int i = 0; i < n; i++) for (int j = 0; j < n; j++) E[i][j] = i == j;
        return 0;
    }
    /* degree m < 13 where eta < theta_m (eta_1 = max(d4, d6) for 3 and 5, eta_2 = max(d6, d8)
     * for 7 and 9; d_k < t <=> n_k < t^k) and ell(A, m) = 0 */
    static const int spins[4] = {6, 4, 4, 4};   /* the vector reaches |A|^7, ^11, ^15, ^19 */
    double n8 = 0.0, n10 = 0.0;
    for (int d = 0; d < 4 && m == 13; d++) {
        if (d == 2) {
            la_matmul(n, A4, A4, A8);
            n8 = norm1(n, A8);
        }
        spin(n, absA, v, spins[d]);
        const double na = d < 2 ? n4 : n6, nb = d < 2 ? n6 : n8;
        const int ka = d < 2 ? 4 : 6;
        if (lt_power(na, theta[d], ka) && lt_power(nb, theta[d], ka + 2) &&
            ell_zero(vmax(n, v), normA, coeff[d]))
            m = 2 * d + 3;
    }
    if (m == 13) {
        la_matmul(n, A8, A2, A10);
        n10 = norm1(n, A10);
        /* smallest s with eta_4 = min(max(d6, d8), max(d8, d10)) <= 4.25 2^s; Higham 2005's s
         * from ||A||_1 bounds the search (and serves when the powers overflowed) */
        int s05 = 0;
        if (!isfinite(normA)) s05 = 1100;
        else if (normA > theta[4]) {
            int e;
            double f = frexp(normA / theta[4], &e);
            s05 = f == 0.5 ? e - 1 : e;
        }
        if (!(isfinite(n6) && isfinite(n8) && isfinite(n10))) s = s05;
        for (; s < s05; s++) {
            double t = ldexp(theta[4], s);
            if (le_power(n8, t, 8) && (le_power(n6, t, 6) || le_power(n10, t, 10))) break;
        }
        /* ell(2^-s A, 13): |2^-s A|^27 = 2^-27s |A|^27, continuing the spun vector */
        for (int j = 0; j < n; j++) v[j] = ldexp(v[j], -19 * s);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) absA[i][j] = ldexp(absA[i][j], -s);
        spin(n, absA, v, 8);
        double r = vmax(n, v) / ldexp(normA, -s) / coeff[4];
        int ell = 0;
        while (ell < 64 && !(r <= ldexp(1.0, 26 * ell))) ell++;   /* ceil(log2(r) / 26), >= 0 */
        s += ell;
        /* powers of 2^-s A: exact rescalings of the powers already formed */
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                A[i][j] = ldexp(A[i][j], -s);
                A2[i][j] = ldexp(A2[i][j], -2 * s);
                A4[i][j] = ldexp(A4[i][j], -4 * s);
                A6[i][j] = ldexp(A6[i][j], -6 * s);
            }
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double id = i == j ? 1.0 : 0.0;
                T[i][j] = A6[i][j] + c[11] * A4[i][j] + c[9] * A2[i][j];
                P[i][j] = c[7] * A6[i][j] + c[5] * A4[i][j] + c[3] * A2[i][j] + c[1] * id;
                W[i][j] = c[12] * A6[i][j] + c[10] * A4[i][j] + c[8] * A2[i][j];
                V[i][j] = c[6] * A6[i][j] + c[4] * A4[i][j] + c[2] * A2[i][j] + c[0] * id;
            }
        LaMat X;
        la_matmul(n, A6, W, X);   /* V = A6 (c12 A6 + c10 A4 + c8 A2) + ... */
        for (int i = 0; i < n; i++) for (int j = 0; j < n; j++) V[i][j] += X[i][j];
        la_matmul(n, A6, T, X);   /* U = A (A6 (A6 + c11 A4 + c9 A2) + ...) */
        for (int i = 0; i < n; i++) for (int j = 0; j < n; j++) X[i][j] += P[i][j];
        la_matmul(n, A, X, U);
    } else {
        /* U = A sum_i b_(2i+1) A^(2i), V = sum_i b_(2i) A^(2i), i = 0..(m-1)/2 */
        const double *b = m == 3 ? b3 : m == 5 ? b5 : m == 7 ? b7 : b9;
        if (m == 9) la_matmul(n, A4, A4, A8);
        LaMat *pw[5] = {NULL, &A2, &A4, &A6, &A8};
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double id = i == j ? 1.0 : 0.0, u = b[1] * id, w = b[0] * id;
                for (int k = 1; 2 * k <= m - 1; k++) {
                    u += b[2 * k + 1] * (*pw[k])[i][j];
                    w += b[2 * k] * (*pw[k])[i][j];
                }
                T[i][j] = u;
                V[i][j] = w;
            }
        la_matmul(n, A, T, U);
    }
    /* r_m = (V - U)^-1 (V + U) = I + 2 (V - U)^-1 U: the second form keeps the small entries
     * of e^A (e.g. Phi_q,qd ~ dt) free of the cancellation of V's identity part; then square
     * s times */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            P[i][j] = V[i][j] - U[i][j];
            E[i][j] = U[i][j];
        }
    la_lu_solve(n, P, n, E);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) E[i][j] = 2.0 * E[i][j] + (i == j ? 1.0 : 0.0);
    for (int k = 0; k < s; k++) {
        la_matmul(n, E, E, T);
        memcpy(E, T, sizeof T);
    }
    return s;
}

/* ---- la_quiet (linalg.h) ------------------------------------------------------------------ */

/* Cholesky factor L of the n x n symmetric A (A = L L^T): 0, or 1 if A is not positive definite
 * to working precision (a pivot below 1e-12 of the largest diagonal element) */
static int chol(int n, const double A[LA_QDOF][LA_QDOF], double L[LA_QDOF][LA_QDOF]) {
    double big = 0.0;
    for (int i = 0; i < n; i++) big = fmax(big, fabs(A[i][i]));
    if (!(big > 0) || !isfinite(big)) return 1;
    memset(L, 0, sizeof(double) * LA_QDOF * LA_QDOF);
    for (int j = 0; j < n; j++) {
        double d = A[j][j];
        for (int k = 0; k < j; k++) d -= L[j][k] * L[j][k];
        if (!(d > 1e-12 * big)) return 1;
        L[j][j] = sqrt(d);
        for (int i = j + 1; i < n; i++) {
            double s = A[i][j];
            for (int k = 0; k < j; k++) s -= L[i][k] * L[j][k];
            L[i][j] = s / L[j][j];
        }
    }
    return 0;
}

/* x = A^-1 b from A's Cholesky factor L */
static void chol_solve(int n, const double L[LA_QDOF][LA_QDOF], const double *b, double *x) {
    double y[LA_QDOF];
    for (int i = 0; i < n; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++) s -= L[i][k] * y[k];
        y[i] = s / L[i][i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = y[i];
        for (int k = i + 1; k < n; k++) s -= L[k][i] * x[k];
        x[i] = s / L[i][i];
    }
}

static double quad(int n, const double A[LA_QDOF][LA_QDOF], const double *x) {
    double s = 0.0;
    for (int i = 0; i < n; i++)
        for (int k = 0; k < n; k++) s += x[i] * A[i][k] * x[k];
    return s;
}

int la_quiet_init(LaQuiet *qb, int n, const double *Minv, const double *K, const double *B,
                  const double *F0, const double *F1, int ni, const double *e, const double *f,
                  const double *lq, const double *lv, const double *sigma) {
    double Lk[LA_QDOF][LA_QDOF], Lm[LA_QDOF][LA_QDOF], Mi[LA_QDOF][LA_QDOF], rhs[LA_QDOF];
    memset(qb, 0, sizeof *qb);
    if (n < 1 || n > LA_QDOF || ni < 1 || ni > LA_QIND) return 0;
    qb->n = n;
    qb->ni = ni;
    for (int i = 0; i < n; i++)
        for (int k = 0; k < n; k++) {
            qb->K[i][k] = 0.5 * (K[i * n + k] + K[k * n + i]);
            Mi[i][k] = 0.5 * (Minv[i * n + k] + Minv[k * n + i]);
        }
    if (chol(n, qb->K, Lk) || chol(n, Mi, Lm)) return 0;
    for (int c = 0; c < n; c++) {   /* M = Minv^-1, column by column */
        double ec[LA_QDOF] = {0}, col[LA_QDOF];
        ec[c] = 1.0;
        chol_solve(n, Lm, ec, col);
        for (int i = 0; i < n; i++) qb->M[i][c] = col[i];
    }
    chol_solve(n, Lk, F1, qb->a1);   /* K a1 = F1, K a0 = F0 - B a1 */
    for (int i = 0; i < n; i++) {
        double s = F0[i];
        for (int k = 0; k < n; k++) s -= B[i * n + k] * qb->a1[k];
        rhs[i] = s;
    }
    chol_solve(n, Lk, rhs, qb->a0);
    for (int j = 0; j < ni; j++) {
        double al = e[j], be = f[j], sc = fabs(e[j]), sl = fabs(f[j]), y[LA_QDOF];
        for (int i = 0; i < n; i++) {
            qb->lq[j][i] = lq[j * n + i];
            qb->lv[j][i] = lv[j * n + i];
            al += qb->lq[j][i] * qb->a0[i] + qb->lv[j][i] * qb->a1[i];
            be += qb->lq[j][i] * qb->a1[i];
            sc += fabs(qb->lq[j][i] * qb->a0[i]) + fabs(qb->lv[j][i] * qb->a1[i]);
            sl += fabs(qb->lq[j][i] * qb->a1[i]);
        }
        chol_solve(n, Lk, qb->lq[j], y);
        double d2 = 0.0;
        for (int i = 0; i < n; i++) d2 += qb->lq[j][i] * y[i];
        d2 += quad(n, Mi, qb->lv[j]);
        qb->alpha[j] = sigma[j] * al;
        qb->beta[j] = sigma[j] * be;
        qb->dual[j] = sqrt(fmax(d2, 0.0));
        qb->scale[j] = sc;
        qb->slope[j] = sl;
        if (!isfinite(al) || !isfinite(be) || !isfinite(qb->dual[j])) return 0;
    }
    return 1;
}

double la_quiet_length(const LaQuiet *qb, const double *s, double x) {
    const int n = qb->n;
    double hq[LA_QDOF], hv[LA_QDOF];
    for (int i = 0; i < n; i++) {   /* the homogeneous part: s - s_p(x) */
        hq[i] = s[i] - (qb->a0[i] + qb->a1[i] * x);
        hv[i] = s[n + i] - qb->a1[i];
    }
    const double r = sqrt(fmax(quad(n, qb->K, hq) + quad(n, qb->M, hv), 0.0));
    if (!isfinite(r)) return 0.0;
    double J = INFINITY;
    for (int j = 0; j < qb->ni; j++) {
        /* rounding: 1e-12 of every magnitude that enters Q_j (thousands of ulps) */
        double mag = qb->scale[j] + qb->slope[j] * fabs(x);
        for (int i = 0; i < n; i++) mag += fabs(qb->lq[j][i] * s[i]) + fabs(qb->lv[j][i] * s[n + i]);
        const double v = qb->alpha[j] + qb->beta[j] * x - qb->dual[j] * r * (1.0 + 1e-9) - 1e-12 * mag;
        if (!(v > 0)) return 0.0;
        /* the affine part falls at beta_j (its margin's growth 1e-12 slope_j counted as a
         * fall): half the way to where it would meet the bound, so that a crossing is
         * approached in steps that halve */
        const double fall = -qb->beta[j] + 2e-12 * qb->slope[j];
        if (fall > 0) J = fmin(J, 0.5 * v / fall);
    }
    return J;
}
