/*
 * pil_arm.c - processor-in-the-loop harness for qemu-system-arm -M mps2-an386 (Cortex-M4).
 *
 * The core objects are the very ones linked into the flash image (same compiler, same flags);
 * pil_startup.c adds the vector table at 0x0 and the reset handler; this file adds semihosting
 * I/O (newlib rdimon) and SysTick as the cycle counter. Arguments arrive through the semihosting command line
 * (qemu -semihosting-config ...,arg=pil,arg=<csv>|--synthetic ...).
 * Timing: with -icount shift=0 qemu executes one instruction per ns and SysTick runs at the
 * 25 MHz processor clock of the AN386 model, so one tick = 40 instructions (repeatable).
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "vector_runner.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010UL)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014UL)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018UL)
#define SYS_GET_CMDLINE (0x15)
#define CMDLINE_MAX (2048)

int main(void);

static uint32_t systick_now(void)
{
    return SYST_CVR;
}

static int semihost(int op, void *arg)
{
    register int r0 __asm("r0") = op;
    register void *r1 __asm("r1") = arg;
    __asm volatile ("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static char s_cmdline[CMDLINE_MAX];

/* Calibration: 1 + 2 * 10000 instructions (movw; then subs/bne per iteration). */
static uint32_t calibrate_ticks(void)
{
    const uint32_t a = SYST_CVR;
    __asm volatile ("movw r0, #10000\n1: subs r0, #1\n bne 1b" ::: "r0", "cc");
    const uint32_t b = SYST_CVR;
    return (a - b) & 0xFFFFFFUL;
}

int main(void)
{
    struct {
        char *buf;
        int len;
    } blk = { s_cmdline, CMDLINE_MAX - 1 };
    if (semihost(SYS_GET_CMDLINE, &blk) != 0) {
        printf("# pil: no semihosting command line\n");
        return 2;
    }
    s_cmdline[CMDLINE_MAX - 1] = '\0';

    SYST_RVR = 0xFFFFFFUL;
    SYST_CVR = 0UL;
    SYST_CSR = 5UL;                            /* enable, processor clock, no interrupt */
    const vr_timing_t timing = { systick_now, 0xFFFFFFUL, 1, 40U };
    printf("#t calibration insns=20001 ticks=%lu\n", (unsigned long)calibrate_ticks());

    int rc = 0;
    char *tok = strtok(s_cmdline, " ");   /* argv[0] */
    tok = strtok(NULL, " ");
    while (tok != NULL) {
        const int r = (strcmp(tok, "--synthetic") == 0) ? vr_run_synthetic(stdout, &timing)
                      : (strstr(tok, "/est/") != NULL)    ? vr_run_est_csv(tok, stdout, &timing)
                      : (strstr(tok, "/sens/") != NULL)   ? vr_run_sens_csv(tok, stdout, &timing)
                                                          : vr_run_csv(tok, stdout, &timing);
        if (r != 0) {
            rc = 1;
        }
        tok = strtok(NULL, " ");
    }
    fflush(stdout);
    return rc;
}
