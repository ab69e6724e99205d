/* linalg.h: small dense linear algebra (n <= LA_NMAX) and the matrix exponential shared by the
 * native models' exact steps (plate_model.c, wheelset_model.c). Row-major fixed-size arrays;
 * no globals, no heap. Compiled without fused multiply-add (-ffp-contract=off and the pragma),
 * so every target gives the same bits. */
#ifndef PLATE3DOF_LINALG_H
#define PLATE3DOF_LINALG_H

#define LA_NMAX 12
typedef double LaMat[LA_NMAX][LA_NMAX];

/* Solve A X = B in place (B holds X on return; A is destroyed), LU with partial pivoting of
 * A^T as scipy.linalg.expm solves (see linalg.c). n, nrhs <= LA_NMAX. A zero pivot gives
 * inf/nan, which the callers' finiteness checks catch. */
void la_lu_solve(int n, LaMat A, int nrhs, LaMat B);

/* R = X Y (n x n) */
void la_matmul(int n, LaMat X, LaMat Y, LaMat R);

/* E = e^A (n x n; A is destroyed): scaling and squaring with Pade approximants, the algorithm
 * of scipy.linalg.expm (Al-Mohy and Higham 2009). Returns s, the number of squarings (its cost
 * beyond the Pade part's few products: about log2 of ||A|| / 4.25, up to 1100 for an overflowed
 * A), which the unilateral models' work budgets weigh. */
int la_expm(int n, LaMat A, LaMat E);

/* ---- a closed-form bound on when a contact can next change (the unilateral models' long
 * co-simulation steps) ------------------------------------------------------------------------
 * For M qdd + B qd + K q = F0 + F1 x (n <= LA_QDOF DOF, M, K symmetric positive definite, B
 * symmetric positive semi-definite: a contact set of the plate or the wheelset with enough
 * supports closed) the exact solution is the particular ramp q_p = a0 + a1 x plus a homogeneous
 * part whose energy E = (qd^T M qd + q^T K q) / 2 never grows (dE/dx = -qd^T B qd). An indicator
 * Q_j = e_j + f_j x + lq_j . q + lv_j . qd is then sigma_j Q_j = alpha_j + beta_j x plus a term
 * of magnitude at most |l_j|_* sqrt(2 E) (Cauchy-Schwarz in the energy product): a bound of the
 * gap function over any length of time from the current state, with no sampling. */
#define LA_QDOF 3
#define LA_QIND 4
typedef struct {
    int n, ni;
    double K[LA_QDOF][LA_QDOF], M[LA_QDOF][LA_QDOF];
    double a0[LA_QDOF], a1[LA_QDOF];      /* the particular solution q_p = a0 + a1 x */
    double alpha[LA_QIND], beta[LA_QIND]; /* sigma_j Q_j of q_p: alpha_j + beta_j x */
    double dual[LA_QIND];                 /* |l_j|_* = sqrt(lq K^-1 lq + lv M^-1 lv) */
    double scale[LA_QIND], slope[LA_QIND];/* magnitudes for the rounding margin */
    double lq[LA_QIND][LA_QDOF], lv[LA_QIND][LA_QDOF];
} LaQuiet;

/* Minv, K, B: n x n row-major; F0, F1: the generalised force F0 + F1 x; ni indicators with
 * e, f (ni), lq, lv (ni x n row-major), sigma (ni, +1 or -1: the side that is quiet). Returns
 * 1, or 0 if K or Minv is not positive definite (no bound: the caller samples). */
int la_quiet_init(LaQuiet *qb, int n, const double *Minv, const double *K, const double *B,
                  const double *F0, const double *F1, int ni, const double *e, const double *f,
                  const double *lq, const double *lv, const double *sigma);

/* From the exact state s = (q, qd) at x: a length J such that every sigma_j Q_j stays > 0 on
 * [x, x + J] (with a margin for rounding): 0 when the bound cannot tell, INFINITY for ever. */
double la_quiet_length(const LaQuiet *qb, const double *s, double x);

#endif
