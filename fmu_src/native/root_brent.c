/* root_brent.c: see root_brent.h. */
#include "root_brent.h"

#include <math.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add: the same bits on every target */
#endif

/* scipy/optimize/Zeros/brentq.c, line by line */
double root_brent(RootFunction f, void *ctx, const int *fail, double xa, double xb, double fa,
                  double fb)
{
    const double rtol = 4 * 2.220446049250313e-16;
    double xpre = xa, xcur = xb, fpre = fa, fcur = fb, xblk = 0.0, fblk = 0.0, spre = 0.0,
           scur = 0.0;
    if (fpre == 0) return xpre;
    if (fcur == 0) return xcur;
    for (int it = 0; it < 200; it++) {
        if (fpre != 0 && fcur != 0 && (signbit(fpre) != signbit(fcur))) {
            xblk = xpre;
            fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (fabs(fblk) < fabs(fcur)) {
            xpre = xcur; xcur = xblk; xblk = xpre;
            fpre = fcur; fcur = fblk; fblk = fpre;
        }
        const double delta = (ROOT_XTOL + rtol * fabs(xcur)) / 2, sbis = (xblk - xcur) / 2;
        if (fcur == 0 || fabs(sbis) < delta) return xcur;
        if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
            double stry;
            if (xpre == xblk) {
                stry = -fcur * (xcur - xpre) / (fcur - fpre);   /* interpolate */
            } else {                                           /* extrapolate */
                double dpre = (fpre - fcur) / (xpre - xcur), dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            if (2 * fabs(stry) < fmin(fabs(spre), 3 * fabs(sbis) - delta)) {
                spre = scur;
                scur = stry;
            } else {
                spre = sbis;
                scur = sbis;
            }
        } else {
            spre = sbis;
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        xcur += fabs(scur) > delta ? scur : (sbis > 0 ? delta : -delta);
        fcur = f(ctx, xcur);
        if (*fail) return xcur;
    }
    return xcur;
}

double root_far(RootFunction f, void *ctx, const int *fail, double left, double right,
                double fl, double fr)
{
    if (fl <= 0) return left;
    double x = root_brent(f, ctx, fail, left, right, fl, fr), step = ROOT_XTOL;
    /* the event counts on the far side of the zero: step over a rounding short of it */
    while (!*fail && f(ctx, x) > 0 && x < right) {
        x = fmin(x + step, right);
        step *= 2;
    }
    return x;
}
