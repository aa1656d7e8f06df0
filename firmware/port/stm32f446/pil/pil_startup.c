/*
 * pil_startup.c - bare-metal start-up shared by the PIL harnesses on qemu mps2-an386
 * (pil_arm.c: golden vectors; pil_port.c: whole period with the port's drivers).
 * Copies .data, clears .bss, opens semihosting and exits with main()'s return code, which
 * qemu passes on as its own exit status. Any exception prints and exits 99.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

extern uint32_t _sidata;
extern uint32_t _sdata;
extern uint32_t _edata;
extern uint32_t _sbss;
extern uint32_t _ebss;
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
    const uint32_t *src = &_sidata;
    uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst = *src;
        dst++;
        src++;
    }
    for (dst = &_sbss; dst < &_ebss; dst++) {
        *dst = 0UL;
    }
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
