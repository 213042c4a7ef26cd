/*
 * Golden-trace check of the observer core (host and QEMU Cortex-M4F, same source):
 * replays each trace through mrobs_observer_step with the default gains and checks
 *   - every output sample bit-identical to the stored expected v (and the CRC of the whole
 *     output stream: states, current, premises, memberships, innovation, status, flags),
 *   - accuracy: NRMSE = RMS(v_hat - v_true) / RMS(v_true), first second skipped, <= 2 %.
 * One line per trace; exit 0 only if every trace passes.
 *
 * usage: mrobs_golden_check [--table FILE.bin] [--emit OUT_DIR] TRACE...
 *   TRACE    path without extension (reads TRACE.in and TRACE.exp, see golden_trace.h)
 *   --table  raw mrobs_gain_table_t bytes instead of the linked mrobs_gains_default
 *   --emit   (host) write OUT_DIR/<name>.exp with the outputs of this build (used by
 *            regenerate.py; no bit check then)
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "golden_trace.h"
#include "mrobs/observer.h"

#ifdef MROBS_HAVE_DEFAULT_GAINS
#include "mrobs_gains_default.h"
#endif

#ifdef __arm__
#include "mrobs/qemu_mps2.h"
#else
#include <stdio.h>
#endif

#define NRMSE_LIMIT 0.02
#define SKIP_S 1.0

int g_failures = 0;
int g_checks = 0;

static mrobs_gain_table_t g_table_buf;

static const char *base_name(const char *p)
{
    const char *b = p;
    for (; *p != '\0'; ++p) {
        if (*p == '/') {
            b = p + 1;
        }
    }
    return b;
}

static int load_table(const char *path)
{
#ifdef __arm__
    const int32_t h = mrobs_semihost_open(path, MROBS_SEMIHOST_MODE_RB);
    int ok = (h >= 0) && mrobs_semihost_read(h, &g_table_buf, sizeof g_table_buf) == (int32_t)sizeof g_table_buf;
    if (h >= 0) {
        (void)mrobs_semihost_close(h);
    }
    return ok ? 0 : -1;
#else
    FILE *f = fopen(path, "rb");
    int ok = (f != NULL) && fread(&g_table_buf, 1u, sizeof g_table_buf, f) == sizeof g_table_buf;
    if (f != NULL) {
        (void)fclose(f);
    }
    return ok ? 0 : -1;
#endif
}

#ifdef __arm__
/* Measured stack use of one step: paint STACK_PAINT_BYTES below the caller's stack pointer, run
 * the step, find the deepest word it overwrote. Done every 64th sample (the rest run plainly). */
#define STACK_PAINT_WORDS 256u
#define STACK_PAINT 0xA5C3E1F0u
static uint32_t g_stack_max_bytes = 0u;

static uint32_t __attribute__((noinline)) step_measured(mrobs_observer_t *obs, const mrobs_input_t *in,
                                                        mrobs_output_t *out)
{
    uint32_t sp, k, used;
    volatile uint32_t *base;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    base = (volatile uint32_t *)(uintptr_t)(sp - 4u * STACK_PAINT_WORDS);
    /* this function's own frame is above sp; the area below sp is free until the call */
    for (k = 0; k < STACK_PAINT_WORDS; ++k) {
        base[k] = STACK_PAINT;
    }
    (void)mrobs_observer_step(obs, in, out);
    for (k = 0; k < STACK_PAINT_WORDS && base[k] == STACK_PAINT; ++k) {
    }
    used = 4u * (STACK_PAINT_WORDS - k);
    if (used > g_stack_max_bytes) {
        g_stack_max_bytes = used;
    }
    return out->status;
}
#endif

static int run_trace(const mrobs_gain_table_t *table, const char *name, const char *emit_dir)
{
    static golden_row_t rows[GOLDEN_CHUNK];
    static float v_exp[GOLDEN_CHUNK];
    golden_reader_t r;
    mrobs_observer_t obs;
    mrobs_output_t out;
    uint32_t k = 0u, mismatches = 0u, first_mismatch = 0u, crc = 0u, skip, n_samples;
    uint32_t status_count[3] = {0u, 0u, 0u};
    double maxdiff = 0.0, se = 0.0, sv = 0.0, nrmse;
    int32_t n, err;
    int pass, judged;
    const char *base = base_name(name);
#ifndef __arm__
    FILE *ef = NULL;
#endif

    err = golden_open(&r, name, emit_dir == NULL);
    if (err != 0) {
        test_printf("golden %s: FAIL cannot open or bad header (%d): want %s.in (or the base of a -faults "
                    "trace) and %s.exp\n", base, (int)err, name, name);
        return 1;
    }
    n_samples = r.in_header.n_samples;
    if (emit_dir == NULL && r.exp_header.word[0] != table->crc32) {
        test_printf("golden %s: FAIL generated with gains CRC 0x%08x, linked gains are 0x%08x: the "
                    "gains changed; run test/golden/regenerate.py and commit with the reason\n",
                    base, (unsigned)r.exp_header.word[0], (unsigned)table->crc32);
        golden_close(&r);
        return 1;
    }
    err = mrobs_observer_init(&obs, table);
    if (err != MROBS_OK) {
        test_printf("golden %s: FAIL gain table refused: %s\n", base, mrobs_error_name(err));
        golden_close(&r);
        return 1;
    }
#ifndef __arm__
    if (emit_dir != NULL) {
        char opath[1024];
        golden_header_t h;
        memset(&h, 0, sizeof h);
        (void)snprintf(opath, sizeof opath, "%s/%s.exp", emit_dir, base);
        ef = fopen(opath, "wb");
        if (ef == NULL || fwrite(&h, 1u, GOLDEN_HEADER_BYTES, ef) != GOLDEN_HEADER_BYTES) {
            test_printf("golden %s: FAIL cannot write %s\n", base, opath);
            golden_close(&r);
            return 1;
        }
    }
#endif
    skip = (uint32_t)(SKIP_S / (double)r.in_header.Ts_s + 0.5);
    while ((n = golden_read(&r, rows, v_exp, GOLDEN_CHUNK)) > 0) {
        int32_t i;
        for (i = 0; i < n; ++i, ++k) {
            const mrobs_input_t in = golden_input(&rows[i]);
#ifdef __arm__
            if ((k % 64u) == 0u) {
                (void)step_measured(&obs, &in, &out);
            } else {
                (void)mrobs_observer_step(&obs, &in, &out);
            }
#else
            (void)mrobs_observer_step(&obs, &in, &out);
#endif
            crc = golden_output_crc(crc, &out);
            status_count[out.status <= 2u ? out.status : 2u]++;
            if (emit_dir == NULL) {
                const double d = fabs((double)out.v_rel_mps - (double)v_exp[i]);
                uint32_t a, b;
                memcpy(&a, &out.v_rel_mps, 4u);
                memcpy(&b, &v_exp[i], 4u);
                if (a != b) {
                    if (mismatches == 0u) {
                        first_mismatch = k;
                    }
                    ++mismatches;
                }
                maxdiff = d > maxdiff ? d : maxdiff;
            }
            if (k >= skip) {
                const double e = (double)out.v_rel_mps - (double)rows[i].v_rel_true_mps;
                se += e * e;
                sv += (double)rows[i].v_rel_true_mps * (double)rows[i].v_rel_true_mps;
            }
            v_exp[i] = out.v_rel_mps;
        }
#ifndef __arm__
        if (ef != NULL && fwrite(v_exp, sizeof v_exp[0], (size_t)n, ef) != (size_t)n) {
            test_printf("golden %s: FAIL short write\n", base);
            (void)fclose(ef);
            golden_close(&r);
            return 1;
        }
#endif
    }
    golden_close(&r);
    nrmse = (sv > 0.0) ? sqrt(se / sv) : 1.0;
    if (n < 0 || k != n_samples) {
        test_printf("golden %s: FAIL short read at sample %u of %u\n", base, (unsigned)k, (unsigned)n_samples);
        return 1;
    }
#ifndef __arm__
    if (ef != NULL) {
        golden_header_t h;
        memset(&h, 0, sizeof h);
        memcpy(h.magic, "MRGE0001", 8u);
        h.n_samples = k;
        h.n_channels = 1u;
        h.Ts_s = r.in_header.Ts_s;
        h.word[0] = table->crc32;
        h.word[1] = crc;
        h.word[2] = r.in_crc;
        pass = fseek(ef, 0L, SEEK_SET) == 0 && fwrite(&h, 1u, GOLDEN_HEADER_BYTES, ef) == GOLDEN_HEADER_BYTES;
        pass = (fclose(ef) == 0) && pass;
        test_printf("golden %s: emitted %u samples, out crc 0x%08x, NRMSE %.3f %% (RMS error %.3f mm/s)\n", base,
                    (unsigned)k, (unsigned)crc, 100.0 * nrmse, 1000.0 * sqrt(se / (double)(k - skip)));
        return pass ? 0 : 1;
    }
#endif
    if (r.in_crc != r.exp_header.word[2]) {
        test_printf("golden %s: FAIL the .exp belongs to other inputs (in crc 0x%08x, recorded 0x%08x): "
                    "regenerate\n", base, (unsigned)r.in_crc, (unsigned)r.exp_header.word[2]);
        return 1;
    }
    /* the fault-injection trace pins the rejection paths; its accuracy is not judged */
    judged = strstr(base, "faults") == NULL;
    pass = (mismatches == 0u) && (crc == r.exp_header.word[1]) && (!judged || nrmse <= NRMSE_LIMIT);
    test_printf("golden %s: %s %u samples, bit-identical %s (%u v mismatches, max |dv| %.3g m/s, "
                "out crc 0x%08x %s), NRMSE %.3f %% (%s, RMS error %.3f mm/s)\n",
                base, pass ? "PASS" : "FAIL", (unsigned)k,
                (mismatches == 0u && crc == r.exp_header.word[1]) ? "yes" : "NO", (unsigned)mismatches, maxdiff,
                (unsigned)crc, crc == r.exp_header.word[1] ? "matches" : "DIFFERS", 100.0 * nrmse,
                judged ? "limit 2 %" : "not judged: injected faults", 1000.0 * sqrt(se / (double)(k - skip)));
    test_printf("golden %s: status VALID %u DEGRADED %u INVALID %u, re-inits %u, rejected sprung/unsprung/cmd "
                "%u/%u/%u\n", base, (unsigned)status_count[0], (unsigned)status_count[1], (unsigned)status_count[2],
                (unsigned)obs.health.reinits, (unsigned)obs.health.rejected_sprung,
                (unsigned)obs.health.rejected_unsprung, (unsigned)obs.health.rejected_cmd);
    if (mismatches != 0u) {
        test_printf("golden %s: first mismatch at sample %u\n", base, (unsigned)first_mismatch);
    }
    return pass ? 0 : 1;
}

static int run(int argc, const char **argv)
{
    const mrobs_gain_table_t *table = NULL;
    const char *emit_dir = NULL;
    int i, fails = 0, traces = 0;
#ifdef MROBS_HAVE_DEFAULT_GAINS
    table = &mrobs_gains_default;
#endif
    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--table") == 0 && i + 1 < argc) {
            if (load_table(argv[++i]) != 0) {
                test_printf("mrobs_golden_check: cannot read table %s\n", argv[i]);
                return 2;
            }
            table = &g_table_buf;
        } else if (strcmp(argv[i], "--emit") == 0 && i + 1 < argc) {
            emit_dir = argv[++i];
        } else {
            if (table == NULL) {
                test_printf("mrobs_golden_check: no gain table (gains/default not built; use --table)\n");
                return 2;
            }
            fails += run_trace(table, argv[i], emit_dir);
            ++traces;
        }
    }
#ifdef __arm__
    test_printf("golden: sizeof(mrobs_observer_t) = %u B, sizeof(mrobs_gain_table_t) = %u B, measured stack of "
                "one mrobs_observer_step = %u B (painted %u B below the caller's sp)\n",
                (unsigned)sizeof(mrobs_observer_t), (unsigned)sizeof(mrobs_gain_table_t),
                (unsigned)g_stack_max_bytes, 4u * STACK_PAINT_WORDS);
#endif
    if (traces == 0) {
        test_printf("usage: mrobs_golden_check [--table FILE.bin] [--emit OUT_DIR] TRACE...\n");
        return 2;
    }
    return fails == 0 ? 0 : 1;
}

#ifdef __arm__
int main(void)
{
    const char *argv[16];
    uint32_t argc = mrobs_qemu_argc(), i;
    if (argc > 16u) {
        argc = 16u;
    }
    for (i = 0; i < argc; ++i) {
        argv[i] = mrobs_qemu_argv(i);
    }
    return run((int)argc, argv);
}
#else
int main(int argc, char **argv)
{
    return run(argc, (const char **)argv);
}
#endif
