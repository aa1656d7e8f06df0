/*
 * stm32f446re.ld - STM32F446RE: 512 KiB flash at 0x08000000, 128 KiB SRAM (SRAM1 112 KiB +
 * SRAM2 16 KiB, contiguous) at 0x20000000 (RM0390 2.2.2, 2.3.1; datasheet DS10693).
 * Stack first: MSP grows down from _estack towards 0x20000000, so an overflow faults instead of
 * corrupting .data/.bss. No heap (the core and the port never allocate).
 */
ENTRY(Reset_Handler)

STACK_SIZE = 2048;   /* worst case measured by tools/stack_usage.py (<= 1 KiB required) */

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        *(.glue_7) *(.glue_7t)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        _sstack = .;
        . = . + STACK_SIZE;
        . = ALIGN(8);
        _estack = .;
    } > RAM

    _sidata = LOADADDR(.data);
    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.*) *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    /DISCARD/ : { *(.ARM.attributes.discard) }
}

ASSERT(_ebss - ORIGIN(RAM) <= 128K, "RAM overflow")
