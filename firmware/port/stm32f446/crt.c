/*
 * crt.c - C run-time set-up shared by the flash image (startup.c) and the PIL harnesses on
 * qemu (pil/pil_startup.c): both are Cortex-M images with the same section symbols.
 */
#include <stdint.h>
#include "crt.h"

extern uint32_t _sidata;   /* .data load address in flash */
extern uint32_t _sdata;
extern uint32_t _edata;
extern uint32_t _sbss;
extern uint32_t _ebss;

void crt_init(void)
{
    const uint32_t *src = &_sidata;
    uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst = *src;
        dst++;
        src++;
    }
    dst = &_sbss;
    while (dst < &_ebss) {
        *dst = 0UL;
        dst++;
    }
}
