/*
 * FlexCAN (NXP S32K144 CAN0) driver for the mrobs CAN FD bus, register level, polled.
 *
 * Message buffers (FDCTRL.MBDSR0 = 32-byte payloads: 12 MBs of 40 bytes in the 512-byte RAM):
 *   MB 0,1  rx id rx_ids[0]    MB 2,3  rx id rx_ids[1]    MB 4,5  rx id rx_ids[2]
 *   MB 8    tx id tx_ids[0]    MB 9    tx id tx_ids[1]
 * Two receive MBs per id with individual exact-match masks (MCR.IRMQ): a frame goes to the first
 * free matching MB, so one period of polling jitter never loses a frame; a third frame before
 * the CPU read the first two overwrites the last MB (code OVERRUN, counted as rx_overruns).
 * rx returns pending frames oldest first (MB time stamps). One tx MB per id: a frame whose MB is
 * still pending is not queued (tx_busy) — frames of one id are never reordered.
 * Bus-off: automatic recovery disabled (CTRL1.BOFFREC); on bus-off the driver counts the event,
 * refuses tx (tx_bus_off_drops) and after cfg.busoff_recovery_ms re-enables the controller's
 * recovery (128 x 11 recessive bits); tx resumes when the fault state is active/passive again.
 *
 * No allocation, caller-owned state, every hardware wait bounded.
 */
#ifndef MROBS_FLEXCAN_H
#define MROBS_FLEXCAN_H

#include <stdint.h>

#include "mrobs/can_frame.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MROBS_FLEXCAN_N_RX_IDS 3u
#define MROBS_FLEXCAN_RX_MB_PER_ID 2u
#define MROBS_FLEXCAN_N_TX_IDS 2u
#define MROBS_FLEXCAN_TX_MB0 8u
#define MROBS_FLEXCAN_LAST_MB 11u
#define MROBS_FLEXCAN_MB_PAYLOAD 32u
#define MROBS_FLEXCAN_MB_BYTES (8u + MROBS_FLEXCAN_MB_PAYLOAD)
#define MROBS_FLEXCAN_WAIT_LOOPS 100000u /* bound of every handshake wait */

/* Error codes. */
#define MROBS_FLEXCAN_OK 0
#define MROBS_FLEXCAN_ERR_ARG (-1)
#define MROBS_FLEXCAN_ERR_TIMING (-2)
#define MROBS_FLEXCAN_ERR_FREEZE (-3) /* FRZACK not set in time */
#define MROBS_FLEXCAN_ERR_START (-4)  /* FRZACK/NOTRDY not cleared in time */
#define MROBS_FLEXCAN_ERR_LPM (-5)    /* LPMACK handshake of module disable/enable */
#define MROBS_FLEXCAN_TX_BUSY (-6)    /* the id's tx MB still holds an unsent frame */
#define MROBS_FLEXCAN_TX_BUS_OFF (-7)
#define MROBS_FLEXCAN_TX_BAD_FRAME (-8) /* unknown id or payload > 32 bytes */
#define MROBS_FLEXCAN_NOT_STARTED (-9)

/* Bit timing in time quanta (actual values, not register encodings). */
typedef struct mrobs_flexcan_phase {
    uint32_t presdiv; /* PE clock / tq clock */
    uint32_t propseg; /* tq */
    uint32_t pseg1;   /* tq */
    uint32_t pseg2;   /* tq */
    uint32_t rjw;     /* tq */
} mrobs_flexcan_phase_t;

typedef struct mrobs_flexcan_timing {
    uint32_t pe_clock_hz;          /* protocol engine clock (CLKSRC = 1: SYS_CLK) */
    mrobs_flexcan_phase_t nominal; /* arbitration phase: CBT */
    mrobs_flexcan_phase_t data;    /* data phase: FDCBT */
} mrobs_flexcan_timing_t;

/* Timing for SYS_CLK 80 MHz: 500 kbit/s (80 tq, sample point 80 %) and 2 Mbit/s (20 tq, 75 %). */
extern const mrobs_flexcan_timing_t mrobs_flexcan_timing_80mhz_500k_2m;

/* 0 if every field fits its register (CBT/FDCBT ranges, tq/bit limits), else ERR_TIMING. On
 * success writes the resulting bit rates [bit/s] and sample points [per mille] (any may be NULL). */
int32_t mrobs_flexcan_timing_check(const mrobs_flexcan_timing_t *t, uint32_t *nominal_bps, uint32_t *data_bps,
                                   uint32_t *nominal_sp_permille, uint32_t *data_sp_permille);

typedef struct mrobs_flexcan_config {
    uintptr_t base; /* S32K_FLEXCAN0_BASE on the target */
    mrobs_flexcan_timing_t timing;
    uint32_t rx_ids[MROBS_FLEXCAN_N_RX_IDS]; /* standard ids */
    uint32_t tx_ids[MROBS_FLEXCAN_N_TX_IDS];
    uint32_t busoff_recovery_ms; /* hold-off before recovery is allowed */
} mrobs_flexcan_config_t;

typedef struct mrobs_flexcan {
    mrobs_flexcan_config_t cfg;
    int32_t started; /* 1 after a successful init */
    int32_t bus_off; /* 1 while in bus-off handling */
    uint32_t bus_off_since_ms;
    uint32_t recovery_enabled; /* BOFFREC released, waiting for the controller */
    uint32_t rx_frames;
    uint32_t rx_overruns; /* MB overwritten before it was read */
    uint32_t tx_frames;
    uint32_t tx_busy;
    uint32_t tx_bus_off_drops;
    uint32_t bus_off_events;
} mrobs_flexcan_t;

/* Clock gate, module enable, freeze, CAN FD configuration (FDEN, ISO CRC, BRS, MBDSR0 32 bytes,
 * TDC), bit timing, MB RAM cleared, rx MBs and exact masks, leave freeze. Pins and the PCC gate
 * are the board's job (board.c). Returns MROBS_FLEXCAN_OK or an MROBS_FLEXCAN_ERR_*; on error
 * the device stays not started (rx returns NOT_STARTED, tx refuses). */
int32_t mrobs_flexcan_init(mrobs_flexcan_t *dev, const mrobs_flexcan_config_t *cfg);

/* Oldest pending received frame: 1 and *f filled, 0 none, < 0 NOT_STARTED/ERR_ARG. */
int32_t mrobs_flexcan_rx(mrobs_flexcan_t *dev, mrobs_can_frame_t *f);

/* Queue f on its id's tx MB. MROBS_FLEXCAN_OK or TX_BUSY / TX_BUS_OFF / TX_BAD_FRAME /
 * NOT_STARTED / ERR_ARG. */
int32_t mrobs_flexcan_tx(mrobs_flexcan_t *dev, const mrobs_can_frame_t *f);

/* Fault confinement supervision, call periodically (1 kHz task) with a millisecond clock. */
void mrobs_flexcan_poll_status(mrobs_flexcan_t *dev, uint32_t now_ms);

/* Byte offset of message buffer n in the register block. */
uint32_t mrobs_flexcan_mb_offset(uint32_t n);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_FLEXCAN_H */
