/*
 * S32K144 startup: vector table (16 core exceptions + 123 interrupts, S32K1xx RM "Interrupt
 * channel assignments"), the flash configuration field at 0x400, Reset_Handler.
 *
 * Reset: FPU on (CPACR) before any float instruction, then every word of SRAM_L and SRAM_U
 * written once — the S32K1 SRAM has ECC and a read (or a sub-word write, which is a read-modify-
 * write) of a never-written word raises an ECC error — then .data copied, main called.
 * Unused interrupts and faults spin in Default_Handler: the watchdog (10 ms) resets the MCU.
 */
#include <stdint.h>

#include "mrobs/board.h"

extern uint32_t __stack_top;
extern uint32_t __data_start;
extern uint32_t __data_end;
extern const uint32_t __data_load;
extern uint32_t __bss_start;
extern uint32_t __bss_end;

extern int main(void);

void Reset_Handler(void);
void mrobs_s32k_reset_c(void) __attribute__((noreturn, used));
void Default_Handler(void);

#define N_CORE_VECTORS 16u
#define N_IRQ_VECTORS 123u

void Default_Handler(void)
{
    for (;;) {
        /* no recovery: wait for the watchdog reset */
    }
}

/* SRAM_L 0x1FFF8000..0x1FFFFFFF and SRAM_U 0x20000000..0x20006FFF (S32K144: 32 + 28 KiB). */
__attribute__((naked)) void Reset_Handler(void)
{
    __asm__ volatile("cpsid i\n\t"
                     "ldr r0, =0xE000ED88\n\t" /* CPACR: CP10, CP11 full access */
                     "ldr r1, [r0]\n\t"
                     "orr r1, r1, #(0xF << 20)\n\t"
                     "str r1, [r0]\n\t"
                     "dsb\n\t"
                     "isb\n\t"
                     "ldr r0, =0x1FFF8000\n\t" /* ECC init: write every SRAM word */
                     "ldr r1, =0x20007000\n\t"
                     "movs r2, #0\n\t"
                     "1:\n\t"
                     "str r2, [r0], #4\n\t"
                     "cmp r0, r1\n\t"
                     "blo 1b\n\t"
                     "ldr r0, =__stack_top\n\t"
                     "mov sp, r0\n\t"
                     "b mrobs_s32k_reset_c\n\t"
                     ".ltorg");
}

void mrobs_s32k_reset_c(void)
{
    const uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end; ++dst) {
        *dst = *src;
        ++src; /* MISRA 12.3: no comma operator in the loop header */
    }
    for (uint32_t *dst = &__bss_start; dst < &__bss_end; ++dst) {
        *dst = 0u; /* already 0 from the ECC pass; kept so the image does not rely on it */
    }
    __asm__ volatile("cpsie i");
    (void)main();
    for (;;) {
        /* main never returns; if it does, the watchdog resets */
    }
}

typedef void (*vector_t)(void);

/* Initial MSP as an object pointer, then the handlers: same layout as a plain word table. */
typedef struct vector_table {
    uint32_t *initial_sp;
    vector_t handlers[N_CORE_VECTORS - 1u + N_IRQ_VECTORS];
} vector_table_t;

#define D1 Default_Handler
#define D2 D1, D1
#define D4 D2, D2
#define D8 D4, D4
#define D16 D8, D8
#define D32 D16, D16
#define D64 D32, D32

__attribute__((section(".isr_vector"), used)) const vector_table_t mrobs_s32k_vectors = {
    &__stack_top,
    {
        Reset_Handler,
        Default_Handler, /* NMI */
        Default_Handler, /* HardFault */
        Default_Handler, /* MemManage */
        Default_Handler, /* BusFault */
        Default_Handler, /* UsageFault */
        0,
        0,
        0,
        0,
        Default_Handler, /* SVCall */
        Default_Handler, /* DebugMon */
        0,
        Default_Handler, /* PendSV */
        SysTick_Handler,
        /* 123 peripheral interrupts (64 + 32 + 16 + 8 + 2 + 1): none enabled, FlexCAN is polled */
        D64,
        D32,
        D16,
        D8,
        D2,
        D1,
    },
};

/* Flash configuration field (RM "Flash configuration field description"): backdoor key,
 * FPROT0-3 = 0xFF (no protection), FSEC = 0xFE (unsecure: the debugger can erase and reflash;
 * any other value can lock the part), FOPT = 0x7F, FEPROT = 0xFF, FDPROT = 0xFF. */
__attribute__((section(".flash_config"), used))
const uint8_t mrobs_s32k_flash_config[16] = {0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xFFu,
                                             0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xFEu, 0x7Fu, 0xFFu, 0xFFu};
