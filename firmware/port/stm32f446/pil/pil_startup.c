/*
 * pil_startup.c - bare-metal start-up shared by the PIL harnesses on qemu mps2-an386
 * (pil_arm.c: golden vectors; pil_port.c: whole period with the port's drivers).
 * Runs crt_init() (../crt.c, as the flash image does), opens semihosting and exits with
 * main()'s return code, which qemu passes on as its own exit status. Any exception prints and
 * exits 99.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include "crt.h"

extern uint32_t _estack;
extern void initialise_monitor_handles(void);

void Reset_Handler(void);
void Fault_Handler(void);
void _init(void);
void _fini(void);
int main(void);

/* newlib's crt0 is not linked (-nostartfiles): no constructors to run. */
void _init(void) {}
void _fini(void) {}

void Reset_Handler(void)
{
    crt_init();
    initialise_monitor_handles();
    exit(main());
}

void Fault_Handler(void)
{
    printf("# pil: FAULT\n");
    exit(99);
}

typedef void (*vector_t)(void);
__attribute__((section(".isr_vector"), used))
const vector_t g_pil_vectors[16] = {
    (vector_t)(uintptr_t)&_estack, Reset_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
};
