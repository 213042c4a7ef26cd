/*
 * Register fake of the S32K144 FlexCAN0 block for host tests of firmware/port/cortex-m4f's
 * driver (compiled with MROBS_REG_FAKE: every register access lands in mrobs_reg_fake_read /
 * mrobs_reg_fake_write below). Modelled from the reference manual's FlexCAN chapter:
 *   - MCR handshakes: LPMACK follows MDIS; FRZACK = enabled && FRZ && HALT; NOTRDY while
 *     disabled or frozen (a "stuck" knob keeps FRZACK from ever setting);
 *   - write protection: CBT, FDCBT, FDCTRL, CTRL2, RXIMRn and MCR's configuration bits are
 *     writable only in freeze mode, CTRL1.CLKSRC only while disabled: a write outside is counted
 *     in `violations` (and ignored), so an init sequence in the wrong order fails the test;
 *   - IFLAG1 and ESR1's interrupt flags are write-1-to-clear;
 *   - MB locking: reading a C/S word locks that MB and unlocks the previous; reading TIMER
 *     unlocks; an unlocked FULL/OVERRUN MB that was read is "serviced" = free to receive;
 *   - reception (fake_receive): the first free MB whose ID matches under its RXIMR mask gets the
 *     frame (CODE FULL, time stamp, EDL/BRS/DLC, big-endian payload words, IFLAG); no free one:
 *     the last matching MB is overwritten with CODE OVERRUN; no match: filtered out;
 *   - transmission (fake_transmit): every tx MB with CODE DATA goes out in id order (lowest
 *     first), CODE back to INACTIVE, IFLAG set; nothing goes out while bus-off;
 *   - fault confinement: fake_bus_off sets FLTCONF bus-off + BOFFINT; fake_tick recovers
 *     (FLTCONF active, BOFFDONEINT) once CTRL1.BOFFREC is cleared.
 */
#ifndef MROBS_FLEXCAN_FAKE_H
#define MROBS_FLEXCAN_FAKE_H

#include <stdint.h>

#include "mrobs/can_frame.h"
#include "mrobs/s32k144_regs.h"

#define FAKE_N_MB 12u
#define FAKE_MAX_TX_LOG 64u

typedef struct fake_flexcan {
    uint32_t regs[(CAN_REG_SPAN + 3u) / 4u];
    int32_t locked_mb; /* -1: none */
    uint8_t serviced[FAKE_N_MB];
    uint32_t violations;
    uint32_t freeze_stuck;
    uint32_t timer;
    uint32_t bus_off;
    mrobs_can_frame_t tx_log[FAKE_MAX_TX_LOG];
    uint32_t tx_count;
    uint32_t reads, writes;
} fake_flexcan_t;

void fake_reset(fake_flexcan_t *f); /* reset values of MCR, CTRL1, ... */
uintptr_t fake_base(fake_flexcan_t *f);
uint32_t fake_reg(const fake_flexcan_t *f, uint32_t off); /* peek without side effects */
/* A frame arrives from the bus. Returns the MB it landed in, -1 if filtered. */
int32_t fake_receive(fake_flexcan_t *f, const mrobs_can_frame_t *frame);
/* Transmit every pending tx MB. Returns the number sent. */
uint32_t fake_transmit(fake_flexcan_t *f);
void fake_bus_off(fake_flexcan_t *f);
void fake_tick(fake_flexcan_t *f);

#endif
