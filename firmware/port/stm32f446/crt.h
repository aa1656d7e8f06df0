/*
 * crt.h - C run-time set-up of a Cortex-M image (no newlib crt0: -nostartfiles).
 */
#ifndef CRT_H
#define CRT_H

/* Copy .data from its load address and zero .bss (linker symbols _sidata, _sdata, _edata,
 * _sbss, _ebss). Call first from Reset_Handler, before any C code reads a static. */
void crt_init(void);

#endif
