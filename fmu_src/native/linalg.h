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
 * of scipy.linalg.expm (Al-Mohy and Higham 2009). */
void la_expm(int n, LaMat A, LaMat E);

#endif
