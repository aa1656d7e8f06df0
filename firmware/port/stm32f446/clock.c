/*
 * clock.c - clock tree of the STM32F446RE (RM0390 6.2 clocks, 5.1.4 over-drive, 3.4.1 wait states).
 *
 *   source  HSE 8 MHz, bypass (Nucleo-F446RE: ST-LINK MCO into PH0, solder bridges as shipped)
 *           or, if HSE is not ready within the timeout, HSI 16 MHz.
 *   PLL     VCO in = source / M = 2 MHz (M = 4 for HSE, 8 for HSI; RM0390 advises 2 MHz to limit
 *           jitter), VCO = 2 MHz * N(180) = 360 MHz (100..432), SYSCLK = VCO / P(2) = 180 MHz;
 *           Q = 8 (45 MHz, unused: no USB), R = 2 (unused).
 *   buses   HCLK = 180 MHz (AHB /1), APB1 = 45 MHz (/4, max 45), APB2 = 90 MHz (/2, max 90);
 *           APB1 timer clock = 2 x 45 = 90 MHz (RM0390 6.2: x2 when the APB prescaler != 1).
 *   power   VOS scale 1 + over-drive (180 MHz needs both, RM0390 5.1.4), flash 5 wait states,
 *           prefetch + I/D caches (ART accelerator).
 *   CAN     bxCAN is clocked from APB1 = 45 MHz: bit timing in can_bxcan.c.
 * Every wait is bounded (CLOCK_WAIT_LOOPS); on failure the part stays on HSI 16 MHz and the
 * caller keeps the valve at 0 V.
 */
#include "board.h"
#include "regs.h"

#define CLOCK_WAIT_LOOPS (200000UL)  /* >> HSE start-up (2 ms max) even at 16 MHz HSI */
#define PLL_N            (180UL)
#define PLL_Q            (8UL)
#define PLL_R            (2UL)
#define PLL_VCO_IN_HZ    (2000000UL)

_Static_assert(((PLL_VCO_IN_HZ * PLL_N) / 2UL) == BOARD_SYSCLK_HZ, "PLL does not give 180 MHz");
_Static_assert((BOARD_SYSCLK_HZ / 4UL) == BOARD_APB1_HZ, "APB1 prescaler");

static bool wait_set(volatile const uint32_t *reg, uint32_t mask)
{
    uint32_t n = 0UL;
    bool ok = false;
    while ((!ok) && (n < CLOCK_WAIT_LOOPS)) {
        ok = ((*reg & mask) == mask);
        n++;
    }
    return ok;
}

clock_source_t clock_init(void)
{
    clock_source_t src = CLOCK_HSE_PLL;
    uint32_t pll_m = 4UL;
    uint32_t pll_src = RCC_PLLCFGR_SRC_HSE;

    /* HSE in bypass mode: the ST-LINK drives a square wave, no crystal on X3 */
    RCC_CR |= RCC_CR_HSEBYP;
    RCC_CR |= RCC_CR_HSEON;
    if (!wait_set(&RCC_CR, RCC_CR_HSERDY)) {
        RCC_CR &= ~(RCC_CR_HSEON | RCC_CR_HSEBYP);
        src = CLOCK_HSI_PLL;
        pll_m = 8UL;
        pll_src = 0UL;
    }

    /* voltage scale 1 must be selected before the PLL is enabled (RM0390 5.4.1 VOS note) */
    RCC_APB1ENR |= RCC_APB1ENR_PWREN;
    (void)RCC_APB1ENR;                         /* read back: F4 errata "delay after an RCC peripheral clock enabling" */
    PWR_CR |= PWR_CR_VOS_SCALE1;

    RCC_PLLCFGR = (pll_m << RCC_PLLCFGR_M_POS) | (PLL_N << RCC_PLLCFGR_N_POS) |
                  pll_src |                  /* PLLP = 00: /2 */
                  (PLL_Q << RCC_PLLCFGR_Q_POS) | (PLL_R << RCC_PLLCFGR_R_POS);
    RCC_CR |= RCC_CR_PLLON;
    bool ok = wait_set(&RCC_CR, RCC_CR_PLLRDY);

    if (ok) {
        /* over-drive: ODEN, wait ODRDY, ODSWEN, wait ODSWRDY (RM0390 5.1.4) */
        PWR_CR |= PWR_CR_ODEN;
        ok = wait_set(&PWR_CSR, PWR_CSR_ODRDY);
    }
    if (ok) {
        PWR_CR |= PWR_CR_ODSWEN;
        ok = wait_set(&PWR_CSR, PWR_CSR_ODSWRDY);
    }
    if (ok) {
        /* wait states before raising the clock (RM0390 3.4.1, "Increasing the CPU frequency") */
        FLASH_ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
        ok = ((FLASH_ACR & FLASH_ACR_LATENCY_MSK) == FLASH_ACR_LATENCY_5WS);
    }
    if (ok) {
        RCC_CFGR = (RCC_CFGR & ~RCC_CFGR_PRE_MSK) |
                   RCC_CFGR_HPRE_DIV1 | RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2;
        RCC_CFGR = (RCC_CFGR & ~RCC_CFGR_SW_MSK) | RCC_CFGR_SW_PLL;
        uint32_t n = 0UL;
        while (((RCC_CFGR & RCC_CFGR_SWS_MSK) != RCC_CFGR_SWS_PLL) && (n < CLOCK_WAIT_LOOPS)) {
            n++;
        }
        ok = ((RCC_CFGR & RCC_CFGR_SWS_MSK) == RCC_CFGR_SWS_PLL);
    }
    if (!ok) {
        src = CLOCK_FAILED;
    }
    return src;
}
