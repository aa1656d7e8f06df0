/* violation.c - deliberately non-compliant: `make test-misra` checks that cppcheck's MISRA
 * addon rejects it (so a silently broken `make misra` cannot pass). Never built. */
#include <string.h>

int first_positive(const int *v, int n);

int first_positive(const int *v, int n)
{
    int i;
    char buf[4];
    for (i = 0; i < n; i++) {
        if (v[i] > 0) return i;          /* 15.5 (early return), 15.6 (no braces) */
    }
    memset(buf, 0, 4u + n);              /* 17.7 (ignored result), 10.4 (mixed signedness) */
    return -1;
}
