/* mrobs-hostsim: the SocketCAN side (raw CAN FD socket with kernel receive timestamps).
 *
 * The socket receives the ECU's ObserverOutput and ObserverDiag frames and, with
 * CAN_RAW_RECV_OWN_MSGS, host_sim's own accelerometer frames back: on vcan the kernel stamps one
 * skb per frame, so the timestamp of our own echo is the receive timestamp the ECU's socket sees
 * for the same frame, and (output rx stamp - accel echo stamp) is the bus-to-bus latency through
 * the ECU on one clock. Linux only (host tool, not firmware).
 */
#ifndef MROBS_HOSTSIM_CAN_LINK_H
#define MROBS_HOSTSIM_CAN_LINK_H

#include <stdint.h>

#include "mrobs/can_frame.h"

typedef struct {
    int fd;
    char ifname[32];
    uint32_t rx_drops;    /* SO_RXQ_OVFL: frames the kernel dropped for this socket */
    uint32_t tx_errors;   /* write() failures (ENOBUFS, ENETDOWN etc.) */
    uint32_t link_errors; /* receive errors ENETDOWN/ENXIO/ENODEV: the interface went down */
} mrobs_hs_can_t;

/* Open ifname (CAN FD, MTU 72 required), filter ids[0..n_ids-1] (exact 11-bit match), receive
 * own frames, kernel timestamps. Returns 0, or -1 with a one-line reason in err (the interface
 * missing, not CAN, not FD-capable, ...). */
int mrobs_hs_can_open(mrobs_hs_can_t *c, const char *ifname, const uint32_t *ids, uint32_t n_ids, char *err,
                      uint32_t err_len);

/* Send one frame (FD if f->flags has MROBS_CAN_FLAG_FD). Returns 0, -1 on error (counted). */
int mrobs_hs_can_send(mrobs_hs_can_t *c, const mrobs_can_frame_t *f);

/* Receive one frame, waiting at most timeout_ns (0: poll, < 0: forever). Returns 1 with *f and
 * *ts_ns (kernel receive timestamp, CLOCK_REALTIME ns; 0 if absent) and *own (1: our own frame
 * echoed back), 0 on timeout, -1 on error. */
int mrobs_hs_can_recv(mrobs_hs_can_t *c, mrobs_can_frame_t *f, int64_t *ts_ns, int *own, int64_t timeout_ns);

/* Receive one frame, waiting until fd2 becomes readable too: returns 2 when fd2 is readable
 * (and no frame was read). For the real-time loop (fd2 = timerfd). */
int mrobs_hs_can_recv_or(mrobs_hs_can_t *c, int fd2, mrobs_can_frame_t *f, int64_t *ts_ns, int *own);

void mrobs_hs_can_close(mrobs_hs_can_t *c);

#endif
