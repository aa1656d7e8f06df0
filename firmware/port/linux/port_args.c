/* port_args.c - see port_args.h. */
#include "port_args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

int port_read_key(const char *prog, const char *opt, const char *path, unsigned char *key, unsigned n)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "%s: %s %s: cannot be read (%s)\n", prog, opt, path, strerror(errno));
        return -1;
    }
    char line[256];
    int rc = -1;
    int found = 0;
    while (!found && fgets(line, (int)sizeof line, f) != NULL) {
        size_t len = strcspn(line, "\r\n");
        line[len] = '\0';
        if (len == 0U || line[0] == '#') {
            continue;
        }
        found = 1;
        if (len == 2U * n && strspn(line, "0123456789abcdefABCDEF") == len) {
            for (unsigned i = 0; i < n; i++) {
                char two[3] = { line[2U * i], line[2U * i + 1U], '\0' };
                key[i] = (unsigned char)strtoul(two, NULL, 16);
            }
            rc = 0;
        }
    }
    fclose(f);
    if (rc != 0) {
        fprintf(stderr, "%s: %s %s: expected a line of %u hex digits (a %u-byte key)\n", prog, opt, path,
                2U * n, n);
    }
    return rc;
}
