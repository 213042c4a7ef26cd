/*
 * mrobs — end-to-end protection of CAN frames (AUTOSAR E2E profile 11 style).
 *
 * Layout of every protected frame (checked against the DBC by gen_can.py):
 *   byte 0       CRC-8 SAE J1850: poly 0x1D, init 0xFF, xorout 0xFF, not reflected (crccheck's
 *                Crc8SaeJ1850; check value of "123456789" is 0x4B), computed over
 *                DataID low byte, DataID high byte, bytes 1 .. len-1   (DataID mode "both")
 *   byte 1 [3:0] alive counter 0..14, +1 per frame, 14 wraps to 0 (15 is never sent)
 * The DataID is a per-message 16-bit constant from the DBC (MrobsE2EDataID); it is not sent, so
 * a frame that reaches the wrong receiver, or has its CAN ID corrupted by a gateway, fails the CRC.
 *
 * Receiver (mrobs_e2e_check), per frame, in this order:
 *   length != cfg.length                    -> BAD_LENGTH      rejected, state unchanged
 *   CRC mismatch                            -> BAD_CRC         rejected, state unchanged
 *   counter == 15                           -> BAD_COUNTER     rejected, state unchanged
 *   first frame since init / since timeout  -> INITIAL         accepted, counter becomes reference
 *   delta = (counter - ref) mod 15:
 *     0                                     -> REPEATED        rejected (stale or duplicated)
 *     1                                     -> OK              accepted
 *     2 .. cfg.max_delta_counter            -> OK_SOME_LOST    accepted, delta-1 frames counted lost
 *     > cfg.max_delta_counter               -> WRONG_SEQUENCE  rejected, counter becomes reference
 * Timeout (mrobs_e2e_update_timeout, called by the receiver's periodic task): no accepted frame for
 * longer than cfg.timeout_us -> the channel is timed out (one timeout counted per episode) and
 * the next good frame is INITIAL.
 *
 * Times are a free-running microsecond clock that wraps at 2^32 (71.6 min); all comparisons are
 * wrap-safe for intervals below 2^31 us.
 * C99, no allocation, caller-owned state, no file-scope mutable state.
 */
#ifndef MROBS_CAN_E2E_H
#define MROBS_CAN_E2E_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MROBS_E2E_COUNTER_MODULO 15u /* counter values 0..14 */
#define MROBS_E2E_COUNTER_INVALID 15u
#define MROBS_E2E_MIN_LENGTH 2u /* CRC byte + counter byte */
#define MROBS_E2E_MAX_LENGTH 64u

typedef struct mrobs_e2e_config {
    uint16_t data_id;          /* per-message constant (DBC MrobsE2EDataID) */
    uint8_t length;            /* exact payload length [bytes], 2..64 */
    uint8_t max_delta_counter; /* largest accepted counter step, 1..14 */
    uint32_t timeout_us;       /* receive timeout [us] (0: no timeout supervision) */
} mrobs_e2e_config_t;

typedef struct mrobs_e2e_tx {
    uint8_t counter; /* counter of the next frame, 0..14 */
} mrobs_e2e_tx_t;

typedef enum mrobs_e2e_status {
    MROBS_E2E_OK = 0,
    MROBS_E2E_OK_SOME_LOST = 1,
    MROBS_E2E_INITIAL = 2,
    MROBS_E2E_REPEATED = 3,
    MROBS_E2E_WRONG_SEQUENCE = 4,
    MROBS_E2E_BAD_CRC = 5,
    MROBS_E2E_BAD_LENGTH = 6,
    MROBS_E2E_BAD_COUNTER = 7,
    MROBS_E2E_BAD_ARGUMENT = 8 /* NULL pointer or invalid config: rejected */
} mrobs_e2e_status_t;

/* Receiver state and its health counters (each saturates at UINT32_MAX). */
typedef struct mrobs_e2e_rx {
    uint32_t last_accept_us; /* time of the last accepted frame (or of init) */
    uint8_t ref_counter;     /* counter of the last accepted / resynchronising frame */
    uint8_t synced;          /* 0: next good frame is INITIAL */
    uint8_t timed_out;       /* 1 while in a timeout episode */
    uint8_t reserved;
    uint32_t accepted; /* OK + OK_SOME_LOST + INITIAL */
    uint32_t lost;     /* frames inferred missing from counter steps 2..max_delta */
    uint32_t repeated;
    uint32_t wrong_sequence;
    uint32_t crc_errors;
    uint32_t length_errors; /* BAD_LENGTH + BAD_COUNTER */
    uint32_t timeouts;      /* timeout episodes */
} mrobs_e2e_rx_t;

/* CRC-8 SAE J1850 (poly 0x1D, not reflected) of len bytes, continuing from crc_in (pass 0xFF
 * to start). Returns the register WITHOUT the final xor 0xFF; data may be NULL only if len == 0. */
uint8_t mrobs_crc8_j1850_update(uint8_t crc_in, const uint8_t *data, uint32_t len);

/* The E2E CRC of a frame as defined above (final xor applied). Returns 0 for bad arguments
 * (NULL data, len < 2 or > 64). */
uint8_t mrobs_e2e_crc(uint16_t data_id, const uint8_t *data, uint32_t len);

/* Config sanity: length 2..64, max_delta_counter 1..14. Returns 1 if usable, 0 if not. */
int32_t mrobs_e2e_config_ok(const mrobs_e2e_config_t *cfg);

/* Sender: writes the counter into byte 1 bits 0..3 (bits 4..7 are kept), then the CRC into
 * byte 0, and advances tx->counter. len must equal cfg->length. Returns 0, or -1 on bad
 * arguments (the frame is then untouched). */
int32_t mrobs_e2e_protect(const mrobs_e2e_config_t *cfg, mrobs_e2e_tx_t *tx, uint8_t *data, uint32_t len);

/* Receiver: start supervision at now_us (the timeout runs from here until the first frame). */
void mrobs_e2e_rx_init(mrobs_e2e_rx_t *rx, uint32_t now_us);

/* Receiver: check one received frame at now_us [us] and update rx as in the table above.
 * NULL arguments or a bad config -> MROBS_E2E_BAD_ARGUMENT (rx untouched). */
mrobs_e2e_status_t mrobs_e2e_check(const mrobs_e2e_config_t *cfg, mrobs_e2e_rx_t *rx, const uint8_t *data,
                                   uint32_t len, uint32_t now_us);

/* 1 for the statuses whose data may be used (OK, OK_SOME_LOST, INITIAL), else 0. */
int32_t mrobs_e2e_accepted(mrobs_e2e_status_t st);

/* Receiver: timeout supervision at now_us. Returns 1 while the channel is timed out (no accepted
 * frame for more than cfg->timeout_us), else 0. Counts one timeout per episode. NULL -> 1. */
int32_t mrobs_e2e_update_timeout(const mrobs_e2e_config_t *cfg, mrobs_e2e_rx_t *rx, uint32_t now_us);

/* Short constant name of a status ("OK", "BAD_CRC", ...). */
const char *mrobs_e2e_status_name(mrobs_e2e_status_t st);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_CAN_E2E_H */
