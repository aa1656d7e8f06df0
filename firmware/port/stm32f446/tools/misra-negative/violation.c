/* Known MISRA violations: `make misra-mcu` must report them with the port's suppressions
 * (proves the deviations of misra-deviations.md do not hide everything). Never built. */
#include <stdint.h>

#define RAW_REG (*(volatile uint32_t *)0x40000000UL)   /* 11.4 outside regs.h */

int32_t bad(int32_t a);
int32_t bad(int32_t a)
{
    if (a > 0) {
        return a;                                  /* 15.5: more than one exit */
    }
    RAW_REG = (uint32_t)a;
    return -a;
}
