/*
 * mrobs — one CAN (FD) frame as the application, the E2E layer and every port driver see it.
 *
 * Hardware- and OS-independent: the Linux port converts to/from struct canfd_frame, the
 * S32K144 FlexCAN driver to/from message-buffer words.
 */
#ifndef MROBS_CAN_FRAME_H
#define MROBS_CAN_FRAME_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MROBS_CAN_MAX_DATA 64u /* CAN FD payload limit */
#define MROBS_CAN_STD_ID_MASK 0x7FFu

#define MROBS_CAN_FLAG_FD (1u << 0)  /* FD format (FDF/EDL bit) */
#define MROBS_CAN_FLAG_BRS (1u << 1) /* bit-rate switch in the data phase */
#define MROBS_CAN_FLAG_ESI (1u << 2) /* transmitter was error passive (receive only) */

typedef struct mrobs_can_frame {
    uint32_t id;                      /* 11-bit standard identifier */
    uint8_t len;                      /* payload length [bytes]: 0..8, 12, 16, 20, 24, 32, 48, 64 */
    uint8_t flags;                    /* MROBS_CAN_FLAG_* */
    uint8_t data[MROBS_CAN_MAX_DATA]; /* payload; bytes >= len are undefined */
} mrobs_can_frame_t;

/* DLC code (0..15) -> payload length [bytes] (ISO 11898-1:2015 table for FD frames). */
uint8_t mrobs_can_dlc_to_len(uint8_t dlc);

/* Payload length -> smallest DLC code whose length is >= len (len > 64 -> 15). */
uint8_t mrobs_can_len_to_dlc(uint8_t len);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_CAN_FRAME_H */
