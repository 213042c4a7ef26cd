/*
 * insn_count: QEMU TCG plugin that counts the guest instructions executed per call of one
 * function of a Cortex-M (Thumb) image, for benchmarks ("instructions per call").
 *
 *   qemu-system-arm ... -plugin libmrobs_insn_count.so,start=0x1a0,end=0x1c4,out=calls.txt
 *
 * start/end: the function's address range [start, end) (from the ELF symbol table; the front
 * end tools/qemu/count_insns.py reads it with arm-none-eabi-nm -S). out: file that receives one
 * line per completed call: "<inclusive> <self>".
 *
 * A call begins when the instruction at `start` executes while no call is active. Per call:
 *   self      = instructions executed with PC in [start, end),
 *   inclusive = every instruction executed until the function returns to its caller, i.e. its
 *               own plus those of everything it calls (BL/BLX) or tail-calls (B to another
 *               function that then returns at depth 0).
 * The return is found without register access (API v1 has none): BL/BLX raise the call depth,
 * BX LR / POP {..,PC} / LDR PC,[SP],#n lower it; at depth 0 they end the call. Both are taken
 * into account one instruction late, only if the next executed PC is not the fall-through
 * address, so a condition-failed IT-block return (e.g. "it eq; bxeq lr") is not a return.
 * Counted instructions include condition-failed ones (QEMU calls the plugin for each
 * instruction it issues). Not handled: interrupts taken during a call (their handler's
 * instructions are counted and EXC_RETURN "bx lr" would end the call early): benchmarks run
 * with interrupts disabled, as the mrobs test images do. Single vCPU (mps2 has one core).
 *
 * QEMU API: no Debian package ships qemu-plugin.h (qemu-system-common 7.2 has no -dev part), so
 * the few declarations used are written below from QEMU's documented, stable plugin C API
 * (docs/devel/tcg-plugins.rst, API version 1 as in QEMU 7.2); they are not a copy of the header.
 */
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- QEMU plugin API v1 (QEMU 7.2): the subset this plugin uses ------------------------- */
#define MROBS_QEMU_PLUGIN_EXPORT __attribute__((visibility("default")))
#define QEMU_PLUGIN_VERSION 1

typedef uint64_t qemu_plugin_id_t;

typedef struct qemu_info_t {
    const char *target_name;
    struct {
        int min;
        int cur;
    } version;
    bool system_emulation;
    union {
        struct {
            int smp_vcpus;
            int max_vcpus;
        } system;
    };
} qemu_info_t;

struct qemu_plugin_tb;
struct qemu_plugin_insn;

enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };

typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn, qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
const void *qemu_plugin_insn_data(const struct qemu_plugin_insn *insn);
size_t qemu_plugin_insn_size(const struct qemu_plugin_insn *insn);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
void qemu_plugin_outs(const char *string);

MROBS_QEMU_PLUGIN_EXPORT extern int qemu_plugin_version;
MROBS_QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                                 char **argv);
/* ------------------------------------------------------------------------------------------ */

MROBS_QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

/* Per-instruction user data, packed into the pointer: bits 0..31 vaddr, then flags. */
#define F_IN_RANGE ((uint64_t)1 << 32)
#define F_START ((uint64_t)1 << 33)
#define F_CALL ((uint64_t)1 << 34)
#define F_RETURN ((uint64_t)1 << 35)
#define F_WIDE ((uint64_t)1 << 36) /* 32-bit Thumb-2 encoding */

enum pending { PENDING_NONE, PENDING_CALL, PENDING_RETURN };

static struct {
    uint64_t start, end;
    char out_path[4096];
    /* run state (single vCPU) */
    bool active;
    uint32_t depth;
    enum pending pending;
    uint32_t pending_fallthrough;
    uint64_t incl, self;
    /* completed calls */
    uint64_t *calls; /* pairs: inclusive, self */
    size_t n_calls, cap_calls;
    bool oom;
} g;

static void record_call(void)
{
    if (g.n_calls == g.cap_calls) {
        size_t cap = (g.cap_calls == 0) ? 1024 : 2 * g.cap_calls;
        uint64_t *p = realloc(g.calls, cap * 2 * sizeof *p);
        if (p == NULL) {
            g.oom = true;
            return;
        }
        g.calls = p;
        g.cap_calls = cap;
    }
    g.calls[2 * g.n_calls] = g.incl;
    g.calls[2 * g.n_calls + 1] = g.self;
    ++g.n_calls;
}

static void on_exec(unsigned int vcpu_index, void *userdata)
{
    (void)vcpu_index;
    const uint64_t u = (uint64_t)(uintptr_t)userdata;
    const uint32_t pc = (uint32_t)u;

    /* Resolve the previous call/return now that we know whether it branched. */
    if (g.pending != PENDING_NONE) {
        const bool taken = (pc != g.pending_fallthrough);
        if (taken && (g.pending == PENDING_CALL)) {
            ++g.depth;
        } else if (taken && (g.pending == PENDING_RETURN)) {
            if (g.depth == 0) {
                record_call();
                g.active = false;
            } else {
                --g.depth;
            }
        }
        g.pending = PENDING_NONE;
    }
    if (!g.active) {
        if ((u & F_START) == 0) {
            return;
        }
        g.active = true;
        g.depth = 0;
        g.incl = 0;
        g.self = 0;
    }
    ++g.incl;
    if ((u & F_IN_RANGE) != 0) {
        ++g.self;
    }
    if ((u & (F_CALL | F_RETURN)) != 0) {
        g.pending = ((u & F_CALL) != 0) ? PENDING_CALL : PENDING_RETURN;
        g.pending_fallthrough = pc + (((u & F_WIDE) != 0) ? 4u : 2u);
    }
}

/* Classify a Thumb instruction (ARMv7-M ARM, A5/A7 encodings). */
static uint64_t classify(const uint8_t *b, size_t size)
{
    const uint32_t hw1 = (uint32_t)b[0] | ((uint32_t)b[1] << 8);
    if (size == 2) {
        if (hw1 == 0x4770u) { /* BX LR */
            return F_RETURN;
        }
        if ((hw1 & 0xFF00u) == 0xBD00u) { /* POP {..., PC} */
            return F_RETURN;
        }
        if (hw1 == 0x46F7u) { /* MOV PC, LR */
            return F_RETURN;
        }
        if ((hw1 & 0xFF87u) == 0x4780u) { /* BLX Rm */
            return F_CALL;
        }
        return 0;
    }
    if (size != 4) {
        return 0;
    }
    const uint32_t hw2 = (uint32_t)b[2] | ((uint32_t)b[3] << 8);
    uint64_t f = F_WIDE;
    if (((hw1 & 0xF800u) == 0xF000u) && ((hw2 & 0xC000u) == 0xC000u)) { /* BL / BLX imm */
        f |= F_CALL;
    } else if ((hw1 == 0xE8BDu) && ((hw2 & 0x8000u) != 0)) { /* POP.W / LDMIA SP!, {..., PC} */
        f |= F_RETURN;
    } else if ((hw1 == 0xF85Du) && ((hw2 & 0xFF00u) == 0xFB00u)) { /* LDR PC, [SP], #imm */
        f |= F_RETURN;
    }
    return f;
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    const size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        const uint64_t vaddr = qemu_plugin_insn_vaddr(insn);
        uint64_t u = (uint32_t)vaddr;
        u |= classify(qemu_plugin_insn_data(insn), qemu_plugin_insn_size(insn));
        if ((vaddr >= g.start) && (vaddr < g.end)) {
            u |= F_IN_RANGE;
        }
        if (vaddr == g.start) {
            u |= F_START;
        }
        qemu_plugin_register_vcpu_insn_exec_cb(insn, on_exec, QEMU_PLUGIN_CB_NO_REGS, (void *)(uintptr_t)u);
    }
}

static int cmp_u64(const void *a, const void *b)
{
    const uint64_t x = *(const uint64_t *)a;
    const uint64_t y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

static void at_exit_cb(qemu_plugin_id_t id, void *userdata)
{
    (void)id;
    (void)userdata;
    char line[4096 + 512];
    FILE *f = fopen(g.out_path, "w");
    if (f == NULL) {
        snprintf(line, sizeof line, "insn_count: error: cannot write %s\n", g.out_path);
        qemu_plugin_outs(line);
        return;
    }
    fprintf(f, "# insn_count start=0x%" PRIx64 " end=0x%" PRIx64 " calls=%zu\n", g.start, g.end, g.n_calls);
    fprintf(f, "# inclusive self\n");
    for (size_t i = 0; i < g.n_calls; ++i) {
        fprintf(f, "%" PRIu64 " %" PRIu64 "\n", g.calls[2 * i], g.calls[2 * i + 1]);
    }
    if (g.active) {
        fprintf(f, "# incomplete %" PRIu64 " %" PRIu64 "\n", g.incl, g.self);
    }
    if (g.oom) {
        fprintf(f, "# error out of memory: calls after %zu were not recorded\n", g.n_calls);
    }
    const bool write_ok = (fclose(f) == 0);

    /* Median as count_insns.py reports it: the mean of the middle two for an even count. */
    double median = 0.0;
    uint64_t max = 0;
    if (g.n_calls > 0) {
        uint64_t *incl = malloc(g.n_calls * sizeof *incl);
        if (incl != NULL) {
            for (size_t i = 0; i < g.n_calls; ++i) {
                incl[i] = g.calls[2 * i];
            }
            qsort(incl, g.n_calls, sizeof *incl, cmp_u64);
            const size_t mid = g.n_calls / 2;
            median = ((g.n_calls % 2) != 0) ? (double)incl[mid]
                                            : 0.5 * ((double)incl[mid - 1] + (double)incl[mid]);
            max = incl[g.n_calls - 1];
            free(incl);
        }
    }
    snprintf(line, sizeof line,
             "insn_count: [0x%" PRIx64 ",0x%" PRIx64
             "): %zu calls, instructions per call (inclusive): median %.1f"
             " max %" PRIu64 "%s -> %s%s\n",
             g.start, g.end, g.n_calls, median, max, g.active ? " (one call incomplete)" : "", g.out_path,
             write_ok ? "" : " (WRITE FAILED)");
    qemu_plugin_outs(line);
    free(g.calls);
    g.calls = NULL;
}

static bool parse_u64(const char *text, uint64_t *out)
{
    char *end = NULL;
    const unsigned long long v = strtoull(text, &end, 0);
    if ((end == text) || (*end != '\0')) {
        return false;
    }
    *out = (uint64_t)v;
    return true;
}

MROBS_QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                                 char **argv)
{
    (void)info;
    bool have_start = false, have_end = false, have_out = false;
    char msg[512];
    for (int i = 0; i < argc; ++i) {
        const char *a = argv[i];
        if (strncmp(a, "start=", 6) == 0) {
            have_start = parse_u64(a + 6, &g.start);
        } else if (strncmp(a, "end=", 4) == 0) {
            have_end = parse_u64(a + 4, &g.end);
        } else if (strncmp(a, "out=", 4) == 0) {
            const size_t n = strlen(a + 4);
            have_out = (n > 0) && (n < sizeof g.out_path);
            if (have_out) {
                memcpy(g.out_path, a + 4, n + 1);
            }
        } else {
            snprintf(msg, sizeof msg, "insn_count: error: unknown argument '%s' (want start=, end=, out=)\n",
                     a);
            qemu_plugin_outs(msg);
            return -1;
        }
    }
    if (!have_start || !have_end || !have_out || (g.end <= g.start)) {
        qemu_plugin_outs("insn_count: error: need start=<addr> end=<addr> (end > start) out=<file>\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit_cb, NULL);
    return 0;
}
