/*
 * bypass_gpio.c - the strut's bypass-valve solenoid on PA8 (RM0390 7.4), driven from the core's
 * CMD_StrutActive (ecu_strut_active()).
 *
 * PA8 high = solenoid driver on = solenoid energised = the normally-open bypass CLOSED (active
 * strut). PA8 low or high-impedance = de-energised = bypass OPEN: the strut's passive path, the
 * safe state. The pin is driven high only by bypass_set(true), i.e. only while the core reports
 * the active strut for the step just run.
 * Safe at every moment the software does not drive it:
 *   - reset, and after any reset (watchdog, brown-out, pin reset): GPIO MODER8 = 00 (input, no
 *     pull): PA8 floats, so the driver's gate needs an external pull-down (docs/flashing.md,
 *     "Bypass solenoid") that holds the solenoid off until bypass_init() drives the pin low;
 *   - bypass_init(): the output latch is set low (BSRR reset bit) before the pin becomes an
 *     output, so it never glitches high; the internal pull-down is enabled too (a second,
 *     weaker hold if the output stage were switched off);
 *   - a fault (HardFault, NMI, unexpected interrupt, clock failure): fault_safe_state() calls
 *     bypass_safe() first: register writes only, pin driven low, before the IWDG resets the part.
 */
#include "board.h"
#include "regs.h"

#define BYPASS_PIN        (8U)                        /* PA8 */
#define BYPASS_MODE_SHIFT (2U * BYPASS_PIN)           /* MODER8 / PUPDR8 at bits 17:16 */
#define BYPASS_BSRR_ON    (1UL << BYPASS_PIN)         /* BS8: pin high, solenoid energised */
#define BYPASS_BSRR_OFF   (1UL << (BYPASS_PIN + 16U)) /* BR8: pin low, solenoid de-energised */

void bypass_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
    (void)RCC_AHB1ENR;                         /* read back: F4 errata "delay after an RCC peripheral clock enabling" */
    GPIOA_BSRR = BYPASS_BSRR_OFF;              /* latch low first: the output starts de-energised */
    GPIOA_OTYPER &= ~(1UL << BYPASS_PIN);      /* push-pull */
    GPIOA_PUPDR = (GPIOA_PUPDR & ~(3UL << BYPASS_MODE_SHIFT)) | (GPIO_PULL_DOWN << BYPASS_MODE_SHIFT);
    GPIOA_MODER = (GPIOA_MODER & ~(3UL << BYPASS_MODE_SHIFT)) | (GPIO_MODE_OUTPUT << BYPASS_MODE_SHIFT);
}

void bypass_set(bool energise)
{
    GPIOA_BSRR = energise ? BYPASS_BSRR_ON : BYPASS_BSRR_OFF;
}

void bypass_safe(void)
{
    /* register writes only: usable from HardFault with a broken stack or clock */
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
    GPIOA_BSRR = BYPASS_BSRR_OFF;
    GPIOA_MODER = (GPIOA_MODER & ~(3UL << BYPASS_MODE_SHIFT)) | (GPIO_MODE_OUTPUT << BYPASS_MODE_SHIFT);
}
