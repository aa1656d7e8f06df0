/*
 * iwdg.c - independent watchdog (RM0390 ch. 20), clocked by the LSI RC (32 kHz typ.,
 * 17..47 kHz over the datasheet range).
 *
 *   PR = 0 (/4) -> 8 kHz counter; RLR = 39 -> timeout (RLR + 1) * 4 / f_LSI
 *                = 5.0 ms typ., 3.4 ms at 47 kHz, 9.4 ms at 17 kHz.
 * Refreshed by main.c once per completed control step (every 1 ms), so a hung step, a dead
 * tick or a fault handler that waits (startup.c) resets the part within < 10 ms; reset leaves
 * PA4 Hi-Z, i.e. 0 V at the valve through the amplifier's bias divider. Stopped while a
 * debugger halts the core (DBGMCU_APB1_FZ.DBG_IWDG_STOP) so breakpoints do not reset.
 */
#include "board.h"
#include "regs.h"

#define IWDG_PR_DIV4   (0UL)
#define IWDG_RELOAD    (39UL)
#define IWDG_WAIT      (100000UL)

void iwdg_init(void)
{
    DBGMCU_APB1_FZ |= DBGMCU_IWDG_STOP;
    IWDG_KR = IWDG_KEY_START;                  /* starts the LSI too (RM0390 20.3.1) */
    IWDG_KR = IWDG_KEY_UNLOCK;
    IWDG_PR = IWDG_PR_DIV4;
    IWDG_RLR = IWDG_RELOAD;
    uint32_t n = 0UL;
    while (((IWDG_SR & (IWDG_SR_PVU | IWDG_SR_RVU)) != 0UL) && (n < IWDG_WAIT)) {
        n++;
    }
    IWDG_KR = IWDG_KEY_REFRESH;                /* also re-locks PR/RLR */
}

void iwdg_refresh(void)
{
    IWDG_KR = IWDG_KEY_REFRESH;
}

bool iwdg_caused_reset(void)
{
    const bool was = ((RCC_CSR & RCC_CSR_IWDGRSTF) != 0UL);
    RCC_CSR |= RCC_CSR_RMVF;
    return was;
}
