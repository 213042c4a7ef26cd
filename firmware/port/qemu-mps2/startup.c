/*
 * Startup for qemu-system-arm -M mps2-an386 (Cortex-M4F): vector table, Reset_Handler, fault
 * handlers. Reset enables the FPU before any float instruction, copies .data, zeroes .bss,
 * runs the .init_array constructors, calls main and exits QEMU with main's return value.
 */
#include "mrobs/qemu_mps2.h"

#include <stddef.h>
#include <stdint.h>

/* Symbols of mps2_an386.ld. */
extern uint32_t __stack_top;
extern uint32_t __data_start;
extern uint32_t __data_end;
extern const uint32_t __data_load;
extern uint32_t __bss_start;
extern uint32_t __bss_end;
typedef void (*mrobs_init_fn_t)(void);
extern const mrobs_init_fn_t __init_array_start[];
extern const mrobs_init_fn_t __init_array_end[];

extern int main(void);

void Reset_Handler(void);
void mrobs_reset_c(void) __attribute__((noreturn, used));
void mrobs_hardfault_c(const uint32_t *frame, uint32_t exc_return) __attribute__((noreturn, used));
void HardFault_Handler(void);
void NMI_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);
void Default_Handler(void);

/* System Control Block registers (ARMv7-M ARM, B3.2). */
#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define SCB_CFSR (*(volatile uint32_t *)0xE000ED28u)
#define SCB_HFSR (*(volatile uint32_t *)0xE000ED2Cu)
#define SCB_MMFAR (*(volatile uint32_t *)0xE000ED34u)
#define SCB_BFAR (*(volatile uint32_t *)0xE000ED38u)
#define SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)

/*
 * Reset: CP10/CP11 full access (CPACR bits 20..23) first, then dsb/isb so the next instruction
 * sees the enabled FPU. Naked and written in assembly so the compiler cannot place any VFP
 * instruction (e.g. a register spill) before it.
 */
__attribute__((naked)) void Reset_Handler(void)
{
    __asm__ volatile("ldr r0, =0xE000ED88\n\t"
                     "ldr r1, [r0]\n\t"
                     "orr r1, r1, #(0xF << 20)\n\t"
                     "str r1, [r0]\n\t"
                     "dsb\n\t"
                     "isb\n\t"
                     "b mrobs_reset_c\n\t"
                     ".ltorg");
}

void mrobs_reset_c(void)
{
    const uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end; ++dst) {
        *dst = *src;
        ++src; /* MISRA 12.3: no comma operator in the loop header */
    }
    for (uint32_t *dst = &__bss_start; dst < &__bss_end; ++dst) {
        *dst = 0u;
    }
    for (const mrobs_init_fn_t *fn = __init_array_start; fn < __init_array_end; ++fn) {
        (*fn)();
    }
    const int rc = main();
    if ((rc < 0) || (rc >= (int)MROBS_QEMU_EXIT_HARDFAULT)) {
        /* The OS keeps only 8 bits of an exit status: 256 would read as success. */
        mrobs_semihost_write0("mrobs-qemu: main returned ");
        mrobs_semihost_write_i32((int32_t)rc);
        mrobs_semihost_write0(", out of 0..249; exiting with 254\n");
        mrobs_semihost_exit(MROBS_QEMU_EXIT_BAD_MAIN_RC);
    }
    mrobs_semihost_exit((uint32_t)rc);
}

static void print_reg(const char *name, uint32_t value)
{
    mrobs_semihost_write0(name);
    mrobs_semihost_write_hex32(value);
}

/* frame = stacked r0, r1, r2, r3, r12, lr, pc, xpsr of the faulting context. */
void mrobs_hardfault_c(const uint32_t *frame, uint32_t exc_return)
{
    mrobs_semihost_write0("mrobs-qemu: HardFault:");
    print_reg(" pc=", frame[6]);
    print_reg(" lr=", frame[5]);
    print_reg(" xpsr=", frame[7]);
    print_reg(" cfsr=", SCB_CFSR);
    print_reg(" hfsr=", SCB_HFSR);
    print_reg(" mmfar=", SCB_MMFAR);
    print_reg(" bfar=", SCB_BFAR);
    print_reg(" exc_return=", exc_return);
    mrobs_semihost_write0("; exiting with 250\n");
    mrobs_semihost_exit(MROBS_QEMU_EXIT_HARDFAULT);
}

/* Pick the stack the fault frame was pushed on (EXC_RETURN bit 2: 0 = MSP, 1 = PSP). */
__attribute__((naked)) void HardFault_Handler(void)
{
    __asm__ volatile("tst lr, #4\n\t"
                     "ite eq\n\t"
                     "mrseq r0, msp\n\t"
                     "mrsne r0, psp\n\t"
                     "mov r1, lr\n\t"
                     "b mrobs_hardfault_c");
}

static void fault_exit(const char *what, uint32_t code)
{
    mrobs_semihost_write0("mrobs-qemu: ");
    mrobs_semihost_write0(what);
    print_reg(": cfsr=", SCB_CFSR);
    print_reg(" icsr=", SCB_ICSR);
    mrobs_semihost_write0("; exiting with ");
    mrobs_semihost_write_u32(code);
    mrobs_semihost_writec('\n');
    mrobs_semihost_exit(code);
}

void NMI_Handler(void)
{
    fault_exit("NMI", MROBS_QEMU_EXIT_NMI);
}

void MemManage_Handler(void)
{
    fault_exit("MemManage fault", MROBS_QEMU_EXIT_FAULT);
}

void BusFault_Handler(void)
{
    fault_exit("BusFault", MROBS_QEMU_EXIT_FAULT);
}

void UsageFault_Handler(void)
{
    fault_exit("UsageFault", MROBS_QEMU_EXIT_FAULT);
}

void Default_Handler(void)
{
    fault_exit("unexpected exception (ICSR.VECTACTIVE names it)", MROBS_QEMU_EXIT_UNEXPECTED_IRQ);
}

/* 16 system exceptions + 32 external interrupts (AN386 wires 32, see QEMU hw/arm/mps2.c). */
#define MROBS_N_IRQ 32u
typedef void (*mrobs_handler_t)(void);
typedef struct {
    uint32_t *initial_sp;
    mrobs_handler_t system[15];
    mrobs_handler_t irq[MROBS_N_IRQ];
} mrobs_vector_table_t;

/* Referenced by the link (-u mrobs_vectors) and kept by the linker script's KEEP. */
extern const mrobs_vector_table_t mrobs_vectors;
__attribute__((section(".isr_vector"), used)) const mrobs_vector_table_t mrobs_vectors = {
    &__stack_top,
    {
        Reset_Handler,      /* 1 Reset */
        NMI_Handler,        /* 2 NMI */
        HardFault_Handler,  /* 3 HardFault */
        MemManage_Handler,  /* 4 MemManage */
        BusFault_Handler,   /* 5 BusFault */
        UsageFault_Handler, /* 6 UsageFault */
        NULL,               /* 7 reserved */
        NULL,               /* 8 reserved */
        NULL,               /* 9 reserved */
        NULL,               /* 10 reserved */
        Default_Handler,    /* 11 SVCall */
        Default_Handler,    /* 12 DebugMonitor */
        NULL,               /* 13 reserved */
        Default_Handler,    /* 14 PendSV */
        Default_Handler,    /* 15 SysTick */
    },
    {
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler,
    },
};
