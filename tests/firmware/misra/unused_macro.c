/* unused_macro.c - compliant but for one unused macro (rule 2.5): cppcheck's addon reports it
 * with exit code 0, so `make test-misra` checks that the gate fails on the report itself. Never
 * built. */
#include <stdint.h>

#define UNUSED_LIMIT (3U)

uint32_t twice(uint32_t x);

uint32_t twice(uint32_t x)
{
    return x * 2U;
}
