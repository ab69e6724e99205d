/* root_brent.h: Brent's method, scipy's brentq line by line, for the contact events of the
 * unilateral models (plate_contact.c, wheelset/model.c): the zero of a function evaluated on an
 * exact in-set solution. C11, no globals, no heap. */
#ifndef PLATE3DOF_ROOT_BRENT_H
#define PLATE3DOF_ROOT_BRENT_H

#define ROOT_XTOL 1e-14        /* s: plate3dof.unilateral.ROOT_XTOL */

/* f(ctx, x); a failing evaluation sets *fail (the int the caller passes) and returns anything */
typedef double (*RootFunction)(void *ctx, double x);

/* a zero of f in [xa, xb], fa = f(xa), fb = f(xb) of opposite signs (or one of them 0); stops
 * early once *fail is set */
double root_brent(RootFunction f, void *ctx, const int *fail, double xa, double xb, double fa,
                  double fb);

/* the zero of f in [left, right] (f(left) >= 0 > f(right)) on its far side (f <= 0 there) */
double root_far(RootFunction f, void *ctx, const int *fail, double left, double right,
                double fl, double fr);

#endif
