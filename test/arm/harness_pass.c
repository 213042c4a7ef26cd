/*
 * Harness self-test (passing image): the FPU is on and rounds as IEEE-754 binary32 requires,
 * checked bit-for-bit against golden results that an independent implementation (Python,
 * make_float_golden.py) wrote to a host file, read here over semihosting (SYS_OPEN/FLEN/READ).
 * Also checks the command line the runner passes (ARGS of mrobs_add_arm_test).
 * Exit 0 = all checks passed; 1 = a check failed (each failure is printed).
 */
#include "mrobs/qemu_mps2.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

/* volatile inputs: the compiler must not fold the operations at build time. */
static volatile float v_one = 1.0f, v_three = 3.0f, v_two = 2.0f, v_2p24 = 16777216.0f;
static volatile float v_tenth = 0.1f, v_a = 1.000244140625f /* 1 + 2^-12 */, v_b = 1.00048828125f;
static volatile float v_1e8 = 1e8f, v_22 = 22.0f, v_seven = 7.0f;
static volatile int32_t v_i = 16777217;

static uint32_t float_bits(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

static uint32_t parse_hex32(const char *s, uint32_t *ok)
{
    uint32_t v = 0u;
    uint32_t n = 0u;
    for (; n < 8u; ++n) {
        const char c = s[n];
        uint32_t d;
        if ((c >= '0') && (c <= '9')) {
            d = (uint32_t)(c - '0');
        } else if ((c >= 'a') && (c <= 'f')) {
            d = (uint32_t)(c - 'a') + 10u;
        } else {
            break;
        }
        v = (v << 4) | d;
    }
    *ok = (n == 8u) ? 1u : 0u;
    return v;
}

typedef struct {
    const char *name;
    float value;
} result_t;

int main(void)
{
    uint32_t failures = 0u;
    const float a = v_a;
    const result_t results[] = {
        {"div_1_3", v_one / v_three},   {"sqrt_2", sqrtf(v_two)},
        {"add_2p24_1", v_2p24 + v_one}, {"mul_0.1_3", v_tenth * v_three},
        {"sq_minus_b", a * a - v_b},    {"big_plus_1", (v_1e8 + v_one) - v_1e8},
        {"i2f_2p24p1", (float)v_i},     {"div_22_7", v_22 / v_seven},
    };
    const uint32_t n_results = (uint32_t)(sizeof results / sizeof results[0]);

    /* CPACR: CP10 and CP11 full access (bits 20..23), set by Reset_Handler. */
    const uint32_t cpacr = *(volatile const uint32_t *)0xE000ED88u;
    mrobs_semihost_write0("harness_pass: CPACR = ");
    mrobs_semihost_write_hex32(cpacr);
    mrobs_semihost_writec('\n');
    if ((cpacr & (0xFu << 20)) != (0xFu << 20)) {
        mrobs_semihost_write0("harness_pass: FAIL: FPU not enabled\n");
        ++failures;
    }

    if (mrobs_qemu_argc() != 2u) {
        mrobs_semihost_write0("harness_pass: FAIL: want 'image golden-file' on the command line, got '");
        mrobs_semihost_write0(mrobs_semihost_cmdline());
        mrobs_semihost_write0("'\n");
        return 1;
    }
    const char *golden_path = mrobs_qemu_argv(1);
    static char golden[1024];
    const int32_t len = mrobs_semihost_read_file(golden_path, golden, (uint32_t)sizeof golden);
    if (len <= 0) {
        mrobs_semihost_write0("harness_pass: FAIL: cannot read ");
        mrobs_semihost_write0(golden_path);
        mrobs_semihost_write0(" (status ");
        mrobs_semihost_write_i32(len);
        mrobs_semihost_write0(")\n");
        return 1;
    }
    mrobs_semihost_write0("harness_pass: read ");
    mrobs_semihost_write_i32(len);
    mrobs_semihost_write0(" bytes of ");
    mrobs_semihost_write0(golden_path);
    mrobs_semihost_writec('\n');

    /* Walk the lines "name hexbits"; '#' lines are comments. */
    uint32_t checked = 0u;
    const char *p = golden;
    for (uint32_t line = 0u; (line < 64u) && (*p != '\0'); ++line) {
        const char *eol = strchr(p, '\n');
        const char *next = (eol != NULL) ? eol + 1 : p + strlen(p);
        if (*p != '#') {
            const char *space = strchr(p, ' ');
            uint32_t ok = 0u;
            const uint32_t want = (space != NULL) ? parse_hex32(space + 1, &ok) : 0u;
            const size_t name_len = (space != NULL) ? (size_t)(space - p) : 0u;
            uint32_t found = 0u;
            for (uint32_t i = 0u; (ok != 0u) && (i < n_results); ++i) {
                if ((strlen(results[i].name) == name_len) && (strncmp(results[i].name, p, name_len) == 0)) {
                    const uint32_t got = float_bits(results[i].value);
                    found = 1u;
                    ++checked;
                    mrobs_semihost_write0((got == want) ? "harness_pass: ok   " : "harness_pass: FAIL ");
                    mrobs_semihost_write0(results[i].name);
                    mrobs_semihost_write0(" = ");
                    mrobs_semihost_write_f32(results[i].value, 7u);
                    mrobs_semihost_write0(" bits ");
                    mrobs_semihost_write_hex32(got);
                    mrobs_semihost_write0(" golden ");
                    mrobs_semihost_write_hex32(want);
                    mrobs_semihost_writec('\n');
                    failures += (got == want) ? 0u : 1u;
                }
            }
            if (found == 0u) {
                mrobs_semihost_write0("harness_pass: FAIL: golden line not understood or unknown name\n");
                ++failures;
            }
        }
        p = next;
    }
    if (checked != n_results) {
        mrobs_semihost_write0("harness_pass: FAIL: golden file covers ");
        mrobs_semihost_write_u32(checked);
        mrobs_semihost_write0(" of the results\n");
        ++failures;
    }
    mrobs_semihost_write0((failures == 0u) ? "harness_pass: all checks passed\n" : "harness_pass: FAILED\n");
    return (failures == 0u) ? 0 : 1;
}
