/*
 * S32K144 board bring-up for the mrobs ECU (S32K144EVB-Q100 pin-out: 8 MHz crystal, CAN0 on
 * PTE4/PTE5 to the on-board CAN FD transceiver).
 */
#ifndef MROBS_BOARD_H
#define MROBS_BOARD_H

#include <stdint.h>

#define MROBS_BOARD_CORE_HZ_PLL 80000000u  /* SOSC 8 MHz -> SPLL 160 MHz -> core /2 */
#define MROBS_BOARD_CORE_HZ_FIRC 48000000u /* reset clock (FIRC), used if the PLL fails */

/* Watchdog: LPO 128 kHz, 10 ms timeout, 32-bit refresh, configuration locked. */
void mrobs_board_watchdog_init(void);
void mrobs_board_watchdog_refresh(void);

/* RUN mode clocks: core 80 MHz (SYS_CLK, also the FlexCAN protocol engine clock), bus 40 MHz,
 * flash 26.67 MHz. Returns 0, or -1 if the crystal or the PLL did not become valid within a
 * bounded wait (the core then keeps running from FIRC 48 MHz). */
int32_t mrobs_board_clock_init(void);

/* PCC clock gates of PORTE and FlexCAN0, PTE4 = CAN0_RX, PTE5 = CAN0_TX (ALT5). */
void mrobs_board_can_pins(void);

/* SysTick at 1 kHz from the core clock core_hz; interrupt increments the millisecond tick. */
void mrobs_board_systick_init(uint32_t core_hz);
uint32_t mrobs_board_ticks_ms(void);
uint32_t mrobs_board_clock_us(void); /* monotonic us from ticks and the SysTick counter */

void SysTick_Handler(void);

#endif
