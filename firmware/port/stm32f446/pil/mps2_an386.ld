/* mps2_an386.ld - qemu mps2-an386 (Cortex-M4): 4 MiB code SRAM at 0x0, 4 MiB data SRAM at
 * 0x20000000. PIL harness only. newlib (rdimon) needs a heap for stdio buffers: end..stack. */
ENTRY(Reset_Handler)
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > CODE
    .text : { *(.text .text.*) *(.rodata .rodata.*) KEEP(*(.init)) KEEP(*(.fini)) . = ALIGN(4); } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    .init_array : { KEEP(*(.init_array*)) } > CODE
    .fini_array : { KEEP(*(.fini_array*)) } > CODE
    _sidata = LOADADDR(.data);
    .data : { . = ALIGN(4); _sdata = .; *(.data .data.*) . = ALIGN(4); _edata = .; } > RAM AT > CODE
    .bss (NOLOAD) : { . = ALIGN(4); _sbss = .; __bss_start__ = .; *(.bss .bss.*) *(COMMON) . = ALIGN(4); _ebss = .; __bss_end__ = .; } > RAM
    end = .;
    __end__ = .;
    _estack = ORIGIN(RAM) + LENGTH(RAM);
    __stack = _estack;
    __HeapLimit = _estack - 64K;
}
