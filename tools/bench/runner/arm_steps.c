/*
 * mrobs_bench_steps.elf: Cortex-M4F benchmark image (qemu-system-arm -M mps2-an386). Steps one
 * estimator over a trace so that tools/qemu/count_insns.py can count the instructions of each
 * call of its step function (mrobs_observer_step, mrobs_ekf_step or mrobs_hpf_step).
 *
 *   command line: ts|ekf|ekf-b|hpf TRACE.mrbt      (ekf-b: the EKF with the bias state)
 *
 * TRACE.mrbt (written by tools/bench/matrix.py): "MRBT0001", uint32 n, then n rows of float32
 * [accel_sprung_mps2, accel_unsprung_mps2, current_cmd_A], little-endian. Prints the sample
 * count, the checksum of the v estimates, the state sizes (sizeof on the target: the RAM each
 * estimator needs) and the number of non-VALID steps; exits 0, or 2 with a one-line reason.
 * Interrupts stay off (the port never enables them): nothing else is counted into a call.
 */
#include <stdint.h>
#include <string.h>

#include "mrobs/baselines.h"
#include "mrobs/observer.h"
#include "mrobs/qemu_mps2.h"
#include "mrobs_gains_default.h"

#define MAX_ROWS 40000u

static float g_rows[MAX_ROWS * 3u];
static mrobs_observer_t g_obs;
static mrobs_ekf_t g_ekf; /* ekf and ekf-b */
static mrobs_hpf_t g_hpf;

static int fail(const char *msg, const char *arg)
{
    mrobs_semihost_write0("mrobs_bench_steps: error: ");
    mrobs_semihost_write0(msg);
    mrobs_semihost_write0(arg != NULL ? arg : "");
    mrobs_semihost_write0("\n");
    return 2;
}

int main(void)
{
    const char *est = mrobs_qemu_argv(1u);
    const char *path = mrobs_qemu_argv(2u);
    char hdr[12];
    uint32_t n, k, not_valid = 0u;
    int32_t h, len;
    float sum = 0.0f;
    mrobs_ekf_config_t ecfg;
    mrobs_hpf_config_t hcfg;
    int which;

    if (est == NULL || path == NULL) {
        return fail("usage: ts|ekf|ekf-b|hpf TRACE.mrbt", NULL);
    }
    if (strcmp(est, "ts") == 0) {
        which = 0;
    } else if (strcmp(est, "ekf") == 0) {
        which = 1;
    } else if (strcmp(est, "ekf-b") == 0) {
        which = 1;
    } else if (strcmp(est, "hpf") == 0) {
        which = 2;
    } else {
        return fail("unknown estimator ", est);
    }
    h = mrobs_semihost_open(path, MROBS_SEMIHOST_MODE_RB);
    if (h < 0) {
        return fail("cannot open ", path);
    }
    len = mrobs_semihost_flen(h);
    if (len < 12 || mrobs_semihost_read(h, hdr, 12u) != 12 || memcmp(hdr, "MRBT0001", 8) != 0) {
        return fail("not an MRBT0001 trace: ", path);
    }
    memcpy(&n, hdr + 8, 4);
    if (n == 0u || n > MAX_ROWS || (uint32_t)len != 12u + 12u * n) {
        return fail("trace length does not match its header (or > 40000 rows): ", path);
    }
    if (mrobs_semihost_read(h, g_rows, 12u * n) != (int32_t)(12u * n)) {
        return fail("short read: ", path);
    }
    (void)mrobs_semihost_close(h);

    if (mrobs_observer_init(&g_obs, &mrobs_gains_default) != MROBS_OK ||
        mrobs_ekf_config_from_table(&ecfg, &mrobs_gains_default, 0.03f, 0.03f) != MROBS_OK) {
        return fail("default gain table refused", NULL);
    }
    if (strcmp(est, "ekf-b") == 0) {
        ecfg.n_states = 4u;
    }
    if (mrobs_ekf_init(&g_ekf, &ecfg) != MROBS_OK ||
        mrobs_hpf_config_from_table(&hcfg, &mrobs_gains_default) != MROBS_OK ||
        mrobs_hpf_init(&g_hpf, &hcfg) != MROBS_OK) {
        return fail("default gain table refused", NULL);
    }
    for (k = 0u; k < n; ++k) {
        mrobs_input_t in;
        uint32_t st;
        float v;
        in.accel_sprung_mps2 = g_rows[3u * k];
        in.accel_unsprung_mps2 = g_rows[3u * k + 1u];
        in.current_cmd_A = g_rows[3u * k + 2u];
        in.current_meas_A = 0.0f;
        in.valid_flags = MROBS_IN_REQUIRED;
        if (which == 0) {
            mrobs_output_t o;
            st = mrobs_observer_step(&g_obs, &in, &o);
            v = o.v_rel_mps;
        } else if (which == 1) {
            mrobs_ekf_output_t o;
            st = mrobs_ekf_step(&g_ekf, &in, &o);
            v = o.v_rel_mps;
        } else {
            mrobs_hpf_output_t o;
            st = mrobs_hpf_step(&g_hpf, &in, &o);
            v = o.v_rel_mps;
        }
        sum = sum + v;
        if (st != MROBS_STATUS_VALID) {
            ++not_valid;
        }
    }
    mrobs_semihost_write0("mrobs_bench_steps: ");
    mrobs_semihost_write0(est);
    mrobs_semihost_write0(" samples ");
    mrobs_semihost_write_u32(n);
    mrobs_semihost_write0(" not_valid ");
    mrobs_semihost_write_u32(not_valid);
    mrobs_semihost_write0(" checksum ");
    mrobs_semihost_write_f32(sum, 6u);
    mrobs_semihost_write0(" state_bytes ts ");
    mrobs_semihost_write_u32((uint32_t)sizeof g_obs);
    mrobs_semihost_write0(" ekf ");
    mrobs_semihost_write_u32((uint32_t)sizeof g_ekf);
    mrobs_semihost_write0(" hpf ");
    mrobs_semihost_write_u32((uint32_t)sizeof g_hpf);
    mrobs_semihost_write0("\n");
    return 0;
}
