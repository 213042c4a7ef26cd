/*
 * mrobs_privilege_drop (firmware/port/linux/src/privilege.c), on the host, each case in a forked
 * child so the test process keeps its ids:
 *   - NULL: nothing changes (a root process stays root);
 *   - malformed values ("", "0", "abc", "1:", ":5", "65534:0", "4294967295", "12345678901") are
 *     refused with a reason naming --run-as, before any id changes;
 *   - as root, "65534:65534" and "65534" (gid defaults to uid): real/effective/saved uid and gid
 *     are 65534, no supplementary groups, no capabilities (CapEff/CapPrm 0 in /proc/self/status),
 *     NoNewPrivs 1, setuid(0) fails;
 *   - as uid 65534 (dropped first), "1000" is refused ("cannot switch") and "65534" accepted.
 * Needs root for the drop cases: exits 77 (ctest: skipped, not passed) when not root.
 */
#include <grp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "privilege.h"

static int g_fail;
#define CHECK(cond, what)                                                                          \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            printf("FAIL %s:%d: %s: %s\n", __FILE__, __LINE__, what, #cond);                      \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)

/* value of a hex /proc/self/status field (CapEff, ...) or a decimal one (NoNewPrivs) */
static unsigned long long status_field(const char *name, int base)
{
    char line[256];
    unsigned long long v = ~0ull;
    const size_t n = strlen(name);
    FILE *f = fopen("/proc/self/status", "r");
    if (f == NULL) {
        return v;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        if ((strncmp(line, name, n) == 0) && (line[n] == ':')) {
            v = strtoull(line + n + 1, NULL, base);
            break;
        }
    }
    fclose(f);
    return v;
}

/* child: drop with spec, then exit 0 when everything is as expected for uid/gid, else 10+ */
static int child_drop(const char *spec, uid_t uid, gid_t gid)
{
    char err[256] = "";
    uid_t r, e, s;
    gid_t rg, eg, sg;
    if (mrobs_privilege_drop(spec, err, sizeof err) != 0) {
        printf("  drop %s failed: %s\n", spec, err);
        return 10;
    }
    if ((getresuid(&r, &e, &s) != 0) || (r != uid) || (e != uid) || (s != uid)) {
        return 11;
    }
    if ((getresgid(&rg, &eg, &sg) != 0) || (rg != gid) || (eg != gid) || (sg != gid)) {
        return 12;
    }
    if (getgroups(0, NULL) != 0) {
        return 13;
    }
    if ((status_field("CapEff", 16) != 0u) || (status_field("CapPrm", 16) != 0u)) {
        return 14;
    }
    if (status_field("NoNewPrivs", 10) != 1u) {
        return 15;
    }
    if ((setuid(0) == 0) || (seteuid(0) == 0)) {
        return 16;
    }
    return 0;
}

/* child: must be refused with a one-line reason containing want; ids unchanged */
static int child_refused(const char *spec, const char *want)
{
    char err[256] = "";
    const uid_t before = geteuid();
    if (mrobs_privilege_drop(spec, err, sizeof err) == 0) {
        return 20;
    }
    if ((strstr(err, want) == NULL) || (strchr(err, '\n') != NULL)) {
        printf("  %s: reason '%s' lacks '%s'\n", spec, err, want);
        return 21;
    }
    return (geteuid() == before) ? 0 : 22;
}

static int run_child(int mode, const char *spec, const char *want)
{
    pid_t pid;
    int st = 0;
    fflush(stdout); /* the child must not repeat the parent's buffered lines */
    pid = fork();
    if (pid == 0) {
        int rc;
        /* a supplementary group the drop must remove (root here may have none of its own) */
        const gid_t extra = 4;
        if (setgroups(1u, &extra) != 0) {
            _exit(31);
        }
        if (mode == 0) {
            rc = child_drop(spec, 65534, 65534);
        } else if (mode == 1) {
            rc = child_refused(spec, want);
        } else { /* already unprivileged first */
            char err[256];
            if (mrobs_privilege_drop("65534:65534", err, sizeof err) != 0) {
                _exit(30);
            }
            rc = (mode == 2) ? child_refused(spec, want) : child_drop(spec, 65534, 65534);
        }
        fflush(stdout);
        exit(rc); /* not _exit: a coverage build's counters are written at exit (where allowed) */
    }
    if ((pid < 0) || (waitpid(pid, &st, 0) != pid) || !WIFEXITED(st)) {
        return -1;
    }
    return WEXITSTATUS(st);
}

int main(void)
{
    static const char *const bad[] = {"", "0", "abc", "1:", ":5", "65534:0", "4294967295", "12345678901", "1:2:3"};
    char err[64] = "";
    if (geteuid() != 0) {
        printf("security.privilege: SKIP: needs root for the drop cases (uid %u)\n", (unsigned)geteuid());
        return 77;
    }
    CHECK(mrobs_privilege_drop(NULL, err, sizeof err) == 0 && geteuid() == 0, "NULL keeps the ids");
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        const int rc = run_child(1, bad[i], "want UID or UID:GID");
        if (rc != 0) {
            printf("  malformed '%s': child exit %d\n", bad[i], rc);
        }
        CHECK(rc == 0, "malformed --run-as refused");
    }
    CHECK(run_child(0, "65534:65534", NULL) == 0, "root -> 65534:65534");
    CHECK(run_child(0, "65534", NULL) == 0, "root -> 65534 (gid = uid)");
    CHECK(run_child(2, "1000", "cannot switch") == 0, "uid 65534 cannot switch to 1000");
    CHECK(run_child(3, "65534:65534", NULL) == 0, "uid 65534 asking for itself is fine");
    printf("security.privilege: %d failures\n", g_fail);
    return (g_fail == 0) ? 0 : 1;
}
