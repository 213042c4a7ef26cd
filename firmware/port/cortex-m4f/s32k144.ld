/*
 * Linker script for the NXP S32K144 (512 KiB P-flash, 32 KiB SRAM_L + 28 KiB SRAM_U).
 * Flash: vector table at 0x0 (VTOR reset value), the flash configuration field exactly at
 * 0x400..0x40F (read by the flash controller at reset: FSEC there decides whether the part is
 * secured), code and constants after it. SRAM_L: .data and .bss; SRAM_U: the main stack.
 */
ENTRY(Reset_Handler)

MEMORY
{
    VECTORS (rx)     : ORIGIN = 0x00000000, LENGTH = 0x400
    FLASH_CONFIG (r) : ORIGIN = 0x00000400, LENGTH = 0x10
    FLASH (rx)       : ORIGIN = 0x00000410, LENGTH = 512K - 0x410
    SRAM_L (rwx)     : ORIGIN = 0x1FFF8000, LENGTH = 32K
    SRAM_U (rwx)     : ORIGIN = 0x20000000, LENGTH = 28K
}

__stack_size = 8K;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > VECTORS
    .flash_config : { KEEP(*(.flash_config)) } > FLASH_CONFIG

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.* .constdata)
        . = ALIGN(4);
    } > FLASH

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data :
    {
        . = ALIGN(4);
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > SRAM_L AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > SRAM_L

    /* the main stack: the top __stack_size bytes of SRAM_U, growing down from its end */
    .stack (ORIGIN(SRAM_U) + LENGTH(SRAM_U) - __stack_size) (NOLOAD) :
    {
        . = . + __stack_size;
    } > SRAM_U
    __stack_top = ADDR(.stack) + SIZEOF(.stack);

    . = ALIGN(8);
    end = .;
    _end = .;

    ASSERT(SIZEOF(.isr_vector) == (16 + 123) * 4, "s32k144.ld: vector table size")
    ASSERT(SIZEOF(.flash_config) == 16, "s32k144.ld: flash configuration field missing")
    /DISCARD/ : { *(.note.GNU-stack) }
}
