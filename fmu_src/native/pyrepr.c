/* pyrepr.c: Python's repr of a float in C, so that the native FMUs' messages print a value as
 * the library's ParameterError does (plate3dof.params.format_value). Moved unchanged from
 * plate_model.c; shared by the plate and the wheelset. */
#include "pyrepr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------
 * Python's repr(float(x)): the shortest text that reads back as x, fixed notation for decimal
 * exponents -4..15, else d.ddde+XX.
 * --------------------------------------------------------------------------------------- */
void py_repr(double x, char *out, size_t len)
{
    if (isnan(x)) { snprintf(out, len, "nan"); return; }
    if (isinf(x)) { snprintf(out, len, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { snprintf(out, len, signbit(x) ? "-0.0" : "0.0"); return; }
    char e[48];
    for (int prec = 0; prec <= 16; prec++) {
        snprintf(e, sizeof e, "%.*e", prec, x);
        if (strtod(e, NULL) == x) break;
    }
    /* e is [-]d[.ddd]e[+-]XX, the decimal point as the locale prints it */
    char dig[24];
    int nd = 0, neg = 0;
    const char *c = e;
    if (*c == '-') { neg = 1; c++; }
    for (; *c && *c != 'e' && *c != 'E'; c++)
        if (*c >= '0' && *c <= '9' && nd < 23) dig[nd++] = *c;
    int ex = (*c) ? atoi(c + 1) : 0;
    while (nd > 1 && dig[nd - 1] == '0') nd--;
    dig[nd] = '\0';
    char buf[64];
    size_t k = 0;
    if (neg) buf[k++] = '-';
    if (ex < -4 || ex >= 16) {
        buf[k++] = dig[0];
        if (nd > 1) {
            buf[k++] = '.';
            for (int i = 1; i < nd; i++) buf[k++] = dig[i];
        }
        snprintf(buf + k, sizeof buf - k, "e%c%02d", ex < 0 ? '-' : '+', ex < 0 ? -ex : ex);
    } else if (ex >= 0) {
        for (int i = 0; i <= ex; i++) buf[k++] = i < nd ? dig[i] : '0';
        buf[k++] = '.';
        if (nd > ex + 1)
            for (int i = ex + 1; i < nd; i++) buf[k++] = dig[i];
        else
            buf[k++] = '0';
        buf[k] = '\0';
    } else {
        buf[k++] = '0';
        buf[k++] = '.';
        for (int i = 0; i < -ex - 1; i++) buf[k++] = '0';
        for (int i = 0; i < nd; i++) buf[k++] = dig[i];
        buf[k] = '\0';
    }
    snprintf(out, len, "%s", buf);
}
