/* mrobs-ecu: give up root after the CAN socket is open (issue 7, "Security"). */
#ifndef MROBS_ECU_PRIVILEGE_H
#define MROBS_ECU_PRIVILEGE_H

#include <stddef.h>

/* run_as: "UID" or "UID:GID" (decimal, 1..4294967294; GID defaults to UID), or NULL for "stay as
 * started". With a value: sets PR_SET_NO_NEW_PRIVS; when the process is root, drops the
 * supplementary groups and sets real/effective/saved gid then uid (capabilities go with uid 0);
 * when it is not root, the uid/gid must already be the requested ones. Afterwards it checks that
 * the ids are the requested ones and that root cannot be regained (setuid(0) fails).
 * Returns 0 on success, -1 with a one-line reason in err (never partially dropped and running:
 * the caller exits). */
int mrobs_privilege_drop(const char *run_as, char *err, size_t err_len);

#endif /* MROBS_ECU_PRIVILEGE_H */
