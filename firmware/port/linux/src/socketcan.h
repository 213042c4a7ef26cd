/*
 * mrobs-ecu: SocketCAN raw socket for CAN FD frames (Linux only).
 */
#ifndef MROBS_SOCKETCAN_H
#define MROBS_SOCKETCAN_H

#include <stddef.h>
#include <stdint.h>
#include <time.h>

#include "mrobs/can_frame.h"

typedef struct mrobs_socketcan {
    int fd;
    int ifindex;
    uint32_t rxq_ovfl; /* latest SO_RXQ_OVFL value: frames the kernel dropped for this socket */
    uint32_t rx_frames;
    uint32_t rx_classic; /* classic (non-FD) frames received */
    uint32_t tx_frames;
    uint32_t tx_errors;
} mrobs_socketcan_t;

/* Open a raw CAN socket on ifname for CAN FD: checks the interface exists (SIOCGIFINDEX), is
 * up (SIOCGIFFLAGS) and has MTU CANFD_MTU (SIOCGIFMTU), enables CAN_RAW_FD_FRAMES,
 * SO_TIMESTAMPNS and SO_RXQ_OVFL, sets SO_RCVBUF if rcvbuf_bytes > 0, installs an exact-match filter on the
 * n_ids ids, binds and sets O_NONBLOCK. Returns 0, or -1 with a one-line reason in err (naming the interface
 * and the fix). */
int mrobs_socketcan_open(mrobs_socketcan_t *s, const char *ifname, const uint32_t *ids, size_t n_ids,
                         int rcvbuf_bytes, char *err, size_t err_len);

/* Receive one frame without blocking. 1: *f and *rx_ts (kernel receive timestamp,
 * CLOCK_REALTIME) filled; 0: nothing pending; -1: error (errno set). */
int mrobs_socketcan_recv(mrobs_socketcan_t *s, mrobs_can_frame_t *f, struct timespec *rx_ts);

/* Send one frame (CAN FD if f->flags has MROBS_CAN_FLAG_FD). 0 or -1 (errno set, counted). */
int mrobs_socketcan_send(mrobs_socketcan_t *s, const mrobs_can_frame_t *f);

void mrobs_socketcan_close(mrobs_socketcan_t *s);

#endif /* MROBS_SOCKETCAN_H */
