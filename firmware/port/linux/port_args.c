/* port_args.c - see port_args.h. */
#include "port_args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>

int port_parse_long(const char *prog, const char *opt, const char *text, long lo, long hi, long *out)
{
    char *end = NULL;
    errno = 0;
    long v = strtol(text, &end, 0);
    if (errno != 0 || end == text || *end != '\0' || v < lo || v > hi) {
        fprintf(stderr, "%s: %s %s: expected an integer in %ld..%ld\n", prog, opt, text, lo, hi);
        return -1;
    }
    *out = v;
    return 0;
}

int port_parse_double(const char *prog, const char *opt, const char *text, double lo, double hi,
                      double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(text, &end);
    if (errno != 0 || end == text || *end != '\0' || !(v >= lo && v <= hi)) {
        fprintf(stderr, "%s: %s %s: expected a number in %g..%g\n", prog, opt, text, lo, hi);
        return -1;
    }
    *out = v;
    return 0;
}
