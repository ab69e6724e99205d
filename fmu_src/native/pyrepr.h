/* pyrepr.h: Python's repr(float(x)) in C (pyrepr.c). */
#ifndef PLATE3DOF_PYREPR_H
#define PLATE3DOF_PYREPR_H

#include <stddef.h>

/* The shortest text that reads back as x, fixed notation for decimal exponents -4..15, else
 * d.ddde+XX; nan, inf, -inf, -0.0 as Python prints them. */
void py_repr(double x, char *out, size_t len);

#endif
