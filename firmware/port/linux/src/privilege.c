/* mrobs-ecu privilege drop: see privilege.h. A CAN_RAW socket needs no capability, and once it is
 * bound the process keeps using it after setuid(); nothing else the ECU does needs root (the
 * optional SCHED_FIFO/mlockall of --rt-priority is set up before the drop and survives it). */
#include "privilege.h"

#include <errno.h>
#include <grp.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/prctl.h>
#include <unistd.h>

/* decimal id in s[from, to): 1..4294967294 (0 is root, 4294967295 is (uid_t)-1 "no change") */
static int parse_id(const char *s, size_t from, size_t to, uint32_t *out)
{
    uint64_t v = 0u;
    if ((to <= from) || ((to - from) > 10u)) {
        return -1;
    }
    for (size_t i = from; i < to; ++i) {
        if ((s[i] < '0') || (s[i] > '9')) {
            return -1;
        }
        v = (v * 10u) + (uint64_t)(uint8_t)(s[i] - '0');
    }
    if ((v == 0u) || (v >= 4294967295u)) {
        return -1;
    }
    *out = (uint32_t)v;
    return 0;
}

int mrobs_privilege_drop(const char *run_as, char *err, size_t err_len)
{
    uint32_t uid = 0u;
    uint32_t gid = 0u;
    size_t len;
    size_t colon = 0u;
    int have_colon = 0;
    if (run_as == NULL) {
        return 0;
    }
    len = strlen(run_as);
    for (size_t i = 0u; (i < len) && (have_colon == 0); ++i) {
        if (run_as[i] == ':') {
            colon = i;
            have_colon = 1;
        }
    }
    if ((parse_id(run_as, 0u, (have_colon != 0) ? colon : len, &uid) != 0) ||
        ((have_colon != 0) && (parse_id(run_as, colon + 1u, len, &gid) != 0))) {
        (void)snprintf(err, err_len, "--run-as '%s': want UID or UID:GID, numbers 1..4294967294", run_as);
        return -1;
    }
    if (have_colon == 0) {
        gid = uid;
    }
    if (prctl(PR_SET_NO_NEW_PRIVS, 1L, 0L, 0L, 0L) != 0) {
        (void)snprintf(err, err_len, "--run-as %s: PR_SET_NO_NEW_PRIVS failed: %s", run_as, strerror(errno));
        return -1;
    }
    if ((getuid() == 0u) || (geteuid() == 0u)) {
        if (setgroups(0u, NULL) != 0) {
            (void)snprintf(err, err_len, "--run-as %s: setgroups failed: %s", run_as, strerror(errno));
            return -1;
        }
        if (setresgid((gid_t)gid, (gid_t)gid, (gid_t)gid) != 0) {
            (void)snprintf(err, err_len, "--run-as %s: setresgid(%u) failed: %s", run_as, (unsigned)gid,
                           strerror(errno));
            return -1;
        }
        if (setresuid((uid_t)uid, (uid_t)uid, (uid_t)uid) != 0) {
            (void)snprintf(err, err_len, "--run-as %s: setresuid(%u) failed: %s", run_as, (unsigned)uid,
                           strerror(errno));
            return -1;
        }
    }
    if ((getuid() != (uid_t)uid) || (geteuid() != (uid_t)uid) || (getgid() != (gid_t)gid) ||
        (getegid() != (gid_t)gid)) {
        (void)snprintf(err, err_len, "--run-as %s: running as uid %u gid %u and not root, cannot switch",
                       run_as, (unsigned)getuid(), (unsigned)getgid());
        return -1;
    }
    if ((setuid(0u) == 0) || (seteuid(0u) == 0)) {
        (void)snprintf(err, err_len, "--run-as %s: root could be regained after the drop", run_as);
        return -1;
    }
    return 0;
}
