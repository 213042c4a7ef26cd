/* mrobs-hostsim: SocketCAN raw CAN FD socket (see can_link.h). */
#include "can_link.h"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif
#ifndef CANFD_FDF
#define CANFD_FDF 0x04
#endif

int mrobs_hs_can_open(mrobs_hs_can_t *c, const char *ifname, const uint32_t *ids, uint32_t n_ids, char *err,
                      uint32_t err_len)
{
    memset(c, 0, sizeof *c);
    c->fd = -1;
    if (strlen(ifname) >= IFNAMSIZ) {
        snprintf(err, err_len, "--can '%s': interface name too long", ifname);
        return -1;
    }
    snprintf(c->ifname, sizeof c->ifname, "%s", ifname);
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        snprintf(err, err_len, "socket(PF_CAN): %s (no SocketCAN in this kernel? use tools/mrobs vcan)",
                 strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        snprintf(err, err_len, "--can %s: no such interface (%s)", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    const int ifindex = ifr.ifr_ifindex;
    if (ioctl(fd, SIOCGIFMTU, &ifr) < 0 || ifr.ifr_mtu != (int)CANFD_MTU) {
        snprintf(err, err_len, "--can %s: MTU %d, CAN FD needs %d (ip link set %s mtu 72)", ifname,
                 ifr.ifr_mtu, (int)CANFD_MTU, ifname);
        close(fd);
        return -1;
    }
    const int on = 1;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) < 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &on, sizeof on) < 0 ||
        setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0 ||
        setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) < 0) {
        snprintf(err, err_len, "--can %s: setsockopt: %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    struct can_filter flt[16];
    if (n_ids > 16u) {
        n_ids = 16u;
    }
    for (uint32_t i = 0; i < n_ids; ++i) {
        flt[i].can_id = ids[i];
        flt[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, flt, (socklen_t)(n_ids * sizeof flt[0])) < 0) {
        snprintf(err, err_len, "--can %s: CAN_RAW_FILTER: %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    const int rcvbuf = 1 << 20;
    (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        snprintf(err, err_len, "--can %s: bind: %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    c->fd = fd;
    return 0;
}

int mrobs_hs_can_send(mrobs_hs_can_t *c, const mrobs_can_frame_t *f)
{
    struct canfd_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = f->id & CAN_SFF_MASK;
    cf.len = f->len;
    memcpy(cf.data, f->data, f->len);
    size_t size = CAN_MTU;
    if (f->flags & MROBS_CAN_FLAG_FD) {
        size = CANFD_MTU;
        if (f->flags & MROBS_CAN_FLAG_BRS) {
            cf.flags |= CANFD_BRS;
        }
    }
    /* vcan never blocks for long; ENOBUFS (queue full) is retried a few times, then counted */
    for (int attempt = 0; attempt < 100; ++attempt) {
        const ssize_t n = write(c->fd, &cf, size);
        if (n == (ssize_t)size) {
            return 0;
        }
        if (n < 0 && (errno == ENOBUFS || errno == EAGAIN || errno == EINTR)) {
            const struct timespec ts = {0, 20000};
            nanosleep(&ts, NULL);
            continue;
        }
        break;
    }
    c->tx_errors++;
    return -1;
}

static int read_one(mrobs_hs_can_t *c, mrobs_can_frame_t *f, int64_t *ts_ns, int *own)
{
    struct canfd_frame cf;
    struct iovec iov = {&cf, sizeof cf};
    struct sockaddr_can addr;
    union {
        char buf[CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(uint32_t)) + 64];
        struct cmsghdr align;
    } ctrl;
    struct msghdr msg;
    memset(&msg, 0, sizeof msg);
    msg.msg_name = &addr;
    msg.msg_namelen = sizeof addr;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl.buf;
    msg.msg_controllen = sizeof ctrl.buf;
    const ssize_t n = recvmsg(c->fd, &msg, MSG_DONTWAIT);
    if (n < 0) {
        if (errno == ENETDOWN || errno == ENXIO || errno == ENODEV) {
            /* the interface went down (sk_err, reported once per event): not fatal, the socket
             * stays bound and receives again when the interface is up (fault campaign linkdown) */
            c->link_errors++;
            return 0;
        }
        return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : -1;
    }
    if (n != (ssize_t)CAN_MTU && n != (ssize_t)CANFD_MTU) {
        return 0; /* not a CAN frame: ignore */
    }
    *ts_ns = 0;
    for (struct cmsghdr *cm = CMSG_FIRSTHDR(&msg); cm; cm = CMSG_NXTHDR(&msg, cm)) {
        if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMPNS) {
            struct timespec ts;
            memcpy(&ts, CMSG_DATA(cm), sizeof ts);
            *ts_ns = (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
        } else if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SO_RXQ_OVFL) {
            uint32_t d;
            memcpy(&d, CMSG_DATA(cm), sizeof d);
            c->rx_drops = d;
        }
    }
    *own = (msg.msg_flags & MSG_CONFIRM) ? 1 : 0;
    memset(f, 0, sizeof *f);
    f->id = cf.can_id & CAN_SFF_MASK;
    f->len = cf.len > MROBS_CAN_MAX_DATA ? (uint8_t)MROBS_CAN_MAX_DATA : cf.len;
    memcpy(f->data, cf.data, f->len);
    if (n == (ssize_t)CANFD_MTU) {
        f->flags = (uint8_t)(MROBS_CAN_FLAG_FD | ((cf.flags & CANFD_BRS) ? MROBS_CAN_FLAG_BRS : 0u) |
                             ((cf.flags & CANFD_ESI) ? MROBS_CAN_FLAG_ESI : 0u));
    }
    return 1;
}

static int64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
}

int mrobs_hs_can_recv(mrobs_hs_can_t *c, mrobs_can_frame_t *f, int64_t *ts_ns, int *own, int64_t timeout_ns)
{
    const int64_t end = timeout_ns > 0 ? mono_ns() + timeout_ns : 0;
    for (;;) {
        const int r = read_one(c, f, ts_ns, own);
        if (r != 0) {
            return r;
        }
        int ms;
        if (timeout_ns < 0) {
            ms = -1;
        } else if (timeout_ns == 0) {
            return 0;
        } else {
            const int64_t left = end - mono_ns();
            if (left <= 0) {
                return 0;
            }
            ms = (int)((left + 999999) / 1000000);
        }
        struct pollfd p = {c->fd, POLLIN, 0};
        const int pr = poll(&p, 1, ms);
        if (pr < 0 && errno != EINTR) {
            return -1;
        }
    }
}

int mrobs_hs_can_recv_or(mrobs_hs_can_t *c, int fd2, mrobs_can_frame_t *f, int64_t *ts_ns, int *own)
{
    for (;;) {
        struct pollfd p[2] = {{c->fd, POLLIN, 0}, {fd2, POLLIN, 0}};
        const int pr = poll(p, 2, -1);
        if (pr < 0) {
            if (errno == EINTR) {
                return 2;
            }
            return -1;
        }
        /* POLLERR (interface down) too: read_one consumes the socket error, else poll spins */
        if (p[0].revents & (POLLIN | POLLERR)) {
            const int r = read_one(c, f, ts_ns, own);
            if (r != 0) {
                return r;
            }
        }
        if (p[1].revents & POLLIN) {
            return 2;
        }
    }
}

void mrobs_hs_can_close(mrobs_hs_can_t *c)
{
    if (c->fd >= 0) {
        close(c->fd);
    }
    c->fd = -1;
}
