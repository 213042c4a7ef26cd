/*
 * Linker script for qemu-system-arm -M mps2-an386 (Cortex-M4F, ARM AN386 FPGA image).
 * QEMU's model (hw/arm/mps2.c): ZBT SSRAM1, 4 MiB at 0x00000000 (code, vector table at 0),
 * ZBT SSRAM2&3, 4 MiB at 0x20000000 (data, bss, stack). QEMU loads the ELF's load segments
 * itself, so .data has a load address in CODE and Reset_Handler copies it (as on flash parts).
 */
ENTRY(Reset_Handler)

MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

/* Stack: top of RAM, grows down. The heap is empty on purpose (firmware does not allocate). */
__stack_size = DEFINED(__stack_size) ? __stack_size : 64K;
__stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .isr_vector ORIGIN(CODE) :
    {
        KEEP(*(.isr_vector))
    } > CODE

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.* .constdata)
        . = ALIGN(4);
    } > CODE

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
    .ARM.exidx :
    {
        __exidx_start = .;
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        __exidx_end = .;
    } > CODE

    .init_array :
    {
        . = ALIGN(4);
        __init_array_start = .;
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
        __init_array_end = .;
    } > CODE

    .data :
    {
        . = ALIGN(4);
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > CODE
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    /* newlib's _sbrk (if a test image pulls it in) starts at `end`; the guard keeps firmware from it. */
    . = ALIGN(8);
    end = .;
    _end = .;

    ASSERT(__stack_top - . >= __stack_size, "mps2_an386.ld: RAM overflow, less than __stack_size left for the stack")

    /DISCARD/ : { *(.note.GNU-stack) }
}
