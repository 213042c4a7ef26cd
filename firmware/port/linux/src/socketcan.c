/* mrobs-ecu: SocketCAN raw socket for CAN FD frames. */
#include "socketcan.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif

#define MAX_FILTERS 16u

static int fail(char *err, size_t err_len, int fd, const char *fmt, const char *a, const char *b)
{
    if ((err != NULL) && (err_len > 0u)) {
        (void)snprintf(err, err_len, fmt, a, b);
    }
    if (fd >= 0) {
        (void)close(fd);
    }
    return -1;
}

int mrobs_socketcan_open(mrobs_socketcan_t *s, const char *ifname, const uint32_t *ids, size_t n_ids,
                         int rcvbuf_bytes, char *err, size_t err_len)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    struct can_filter filters[MAX_FILTERS];
    const int on = 1;
    int fd;
    int flags;
    if ((s == NULL) || (ifname == NULL) || (n_ids > MAX_FILTERS)) {
        return fail(err, err_len, -1, "%s%s", "bad arguments", "");
    }
    memset(s, 0, sizeof(*s));
    s->fd = -1;
    if ((strlen(ifname) == 0u) || (strlen(ifname) >= IFNAMSIZ)) {
        return fail(err, err_len, -1, "CAN interface name '%s' is empty or longer than %s characters", ifname,
                    "15");
    }
    fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        if (errno == EAFNOSUPPORT) {
            return fail(err, err_len, -1,
                        "this kernel has no SocketCAN (%s); run under tools/vcan/mrobs_vcan.py run -- "
                        "<command> (%s)",
                        "CONFIG_CAN unset", "QEMU guest with vcan0");
        }
        return fail(err, err_len, -1, "socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: %s%s", strerror(errno), "");
    }
    memset(&ifr, 0, sizeof(ifr));
    (void)snprintf(ifr.ifr_name, sizeof(ifr.ifr_name), "%s", ifname);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        return fail(err, err_len, fd,
                    "CAN interface '%s' not found (create it: ip link add dev %s type vcan && "
                    "ip link set it mtu 72 up)",
                    ifname, ifname);
    }
    s->ifindex = ifr.ifr_ifindex;
    if (ioctl(fd, SIOCGIFFLAGS, &ifr) < 0) {
        return fail(err, err_len, fd, "SIOCGIFFLAGS on '%s' failed: %s", ifname, strerror(errno));
    }
    if ((ifr.ifr_flags & IFF_UP) == 0) {
        return fail(err, err_len, fd, "CAN interface '%s' is down (ip link set %s up)", ifname, ifname);
    }
    if (ioctl(fd, SIOCGIFMTU, &ifr) < 0) {
        return fail(err, err_len, fd, "SIOCGIFMTU on '%s' failed: %s", ifname, strerror(errno));
    }
    if (ifr.ifr_mtu != (int)CANFD_MTU) {
        if ((err != NULL) && (err_len > 0u)) {
            (void)snprintf(err, err_len,
                           "CAN interface '%s' has MTU %d, not 72: the mrobs bus is CAN FD "
                           "(firmware/can/mrobs.dbc); run: ip link set %s mtu 72",
                           ifname, ifr.ifr_mtu, ifname);
        }
        (void)close(fd);
        return -1;
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof(on)) < 0) {
        return fail(err, err_len, fd, "CAN_RAW_FD_FRAMES on '%s' failed: %s", ifname, strerror(errno));
    }
    if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on)) < 0) {
        return fail(err, err_len, fd, "SO_TIMESTAMPNS on '%s' failed: %s", ifname, strerror(errno));
    }
    if (setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on)) < 0) {
        return fail(err, err_len, fd, "SO_RXQ_OVFL on '%s' failed: %s", ifname, strerror(errno));
    }
    if ((rcvbuf_bytes > 0) &&
        (setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf_bytes, sizeof(rcvbuf_bytes)) < 0)) {
        return fail(err, err_len, fd, "SO_RCVBUF on '%s' failed: %s", ifname, strerror(errno));
    }
    for (size_t i = 0u; i < n_ids; ++i) {
        filters[i].can_id = ids[i] & CAN_SFF_MASK;
        filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG; /* exact std data id */
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, (socklen_t)(n_ids * sizeof(filters[0]))) < 0) {
        return fail(err, err_len, fd, "CAN_RAW_FILTER on '%s' failed: %s", ifname, strerror(errno));
    }
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = s->ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        return fail(err, err_len, fd, "bind to '%s' failed: %s", ifname, strerror(errno));
    }
    flags = fcntl(fd, F_GETFL, 0);
    if ((flags < 0) || (fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0)) {
        return fail(err, err_len, fd, "O_NONBLOCK on '%s' failed: %s", ifname, strerror(errno));
    }
    s->fd = fd;
    return 0;
}

int mrobs_socketcan_recv(mrobs_socketcan_t *s, mrobs_can_frame_t *f, struct timespec *rx_ts)
{
    struct canfd_frame cf;
    struct iovec iov;
    struct msghdr msg;
    union {
        char buf[CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(uint32_t))];
        struct cmsghdr align;
    } ctrl;
    struct cmsghdr *c;
    ssize_t n;
    iov.iov_base = &cf;
    iov.iov_len = sizeof(cf);
    memset(&msg, 0, sizeof(msg));
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl.buf;
    msg.msg_controllen = sizeof(ctrl.buf);
    n = recvmsg(s->fd, &msg, MSG_DONTWAIT);
    if (n < 0) {
        return ((errno == EAGAIN) || (errno == EWOULDBLOCK)) ? 0 : -1;
    }
    memset(rx_ts, 0, sizeof(*rx_ts));
    for (c = CMSG_FIRSTHDR(&msg); c != NULL; c = CMSG_NXTHDR(&msg, c)) {
        if ((c->cmsg_level == SOL_SOCKET) && (c->cmsg_type == SO_TIMESTAMPNS)) {
            memcpy(rx_ts, CMSG_DATA(c), sizeof(*rx_ts));
        } else if ((c->cmsg_level == SOL_SOCKET) && (c->cmsg_type == SO_RXQ_OVFL)) {
            memcpy(&s->rxq_ovfl, CMSG_DATA(c), sizeof(s->rxq_ovfl));
        }
    }
    if ((rx_ts->tv_sec == 0) && (rx_ts->tv_nsec == 0)) {
        (void)clock_gettime(CLOCK_REALTIME, rx_ts); /* no kernel stamp: best effort */
    }
    memset(f, 0, sizeof(*f));
    f->id = cf.can_id & CAN_SFF_MASK;
    if (n == (ssize_t)CANFD_MTU) {
        f->len = (uint8_t)((cf.len <= CANFD_MAX_DLEN) ? cf.len : CANFD_MAX_DLEN);
        f->flags = (uint8_t)(MROBS_CAN_FLAG_FD | (((cf.flags & CANFD_BRS) != 0) ? MROBS_CAN_FLAG_BRS : 0u) |
                             (((cf.flags & CANFD_ESI) != 0) ? MROBS_CAN_FLAG_ESI : 0u));
    } else if (n == (ssize_t)CAN_MTU) {
        f->len = (uint8_t)((cf.len <= CAN_MAX_DLEN) ? cf.len : CAN_MAX_DLEN);
        s->rx_classic++;
    } else {
        errno = EPROTO;
        return -1;
    }
    memcpy(f->data, cf.data, f->len);
    s->rx_frames++;
    return 1;
}

int mrobs_socketcan_send(mrobs_socketcan_t *s, const mrobs_can_frame_t *f)
{
    struct canfd_frame cf;
    size_t size;
    ssize_t n;
    memset(&cf, 0, sizeof(cf));
    cf.can_id = f->id & CAN_SFF_MASK;
    if ((f->flags & MROBS_CAN_FLAG_FD) != 0u) {
        cf.len = (uint8_t)((f->len <= CANFD_MAX_DLEN) ? f->len : CANFD_MAX_DLEN);
        /* FD is marked by the CANFD_MTU size (CANFD_FDF exists only from Linux 6.2 on) */
        cf.flags = (uint8_t)(((f->flags & MROBS_CAN_FLAG_BRS) != 0u) ? CANFD_BRS : 0);
        size = CANFD_MTU;
    } else {
        cf.len = (uint8_t)((f->len <= CAN_MAX_DLEN) ? f->len : CAN_MAX_DLEN);
        size = CAN_MTU;
    }
    memcpy(cf.data, f->data, cf.len);
    n = write(s->fd, &cf, size);
    if (n != (ssize_t)size) {
        s->tx_errors++;
        return -1;
    }
    s->tx_frames++;
    return 0;
}

void mrobs_socketcan_close(mrobs_socketcan_t *s)
{
    if ((s != NULL) && (s->fd >= 0)) {
        (void)close(s->fd);
        s->fd = -1;
    }
}
