/*
 * fault_inject.c - test image for make boot-smoke (never flashed): the real startup.c and drivers
 * with this main(), which energises the bypass solenoid (PA8 high), drives the valve to +5 V
 * and then executes an undefined instruction. The UsageFault escalates to HardFault;
 * HardFault_Handler (naked: reloads MSP, then fault_safe_state) must drive PA8 low (bypass
 * open), bring the DAC back to mid-scale (0 V), take CAN off the bus and start the IWDG. tools/boot_smoke.sh checks that sequence in qemu's register log.
 */
#include <stdint.h>
#include "board.h"

int main(void);
int main(void)
{
    bypass_init();
    bypass_set(true);                          /* bypass closed (active strut): the fault must open it */
    valve_dac_init();
    valve_dac_set_mv(5000);                    /* valve driven: the fault must undo this */
    __asm volatile ("udf #0");                 /* permanently undefined: UsageFault -> HardFault */
    return 0;
}
