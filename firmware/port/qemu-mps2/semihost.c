/*
 * Arm semihosting (BKPT 0xAB on M-profile) for the QEMU test port. Operation numbers and
 * parameter blocks: "Semihosting for AArch32 and AArch64", v2.0. QEMU implements them in
 * semihosting/arm-compat-semi.c (file I/O with target=native is on the host file system).
 */
#include "mrobs/qemu_mps2.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>

enum {
    SYS_OPEN = 0x01u,
    SYS_CLOSE = 0x02u,
    SYS_WRITEC = 0x03u,
    SYS_WRITE0 = 0x04u,
    SYS_WRITE = 0x05u,
    SYS_READ = 0x06u,
    SYS_FLEN = 0x0Cu,
    SYS_GET_CMDLINE = 0x15u,
    SYS_EXIT_EXTENDED = 0x20u
};

/* ADP_Stopped_ApplicationExit: with SYS_EXIT_EXTENDED the subcode is the process exit status. */
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

#define CMDLINE_CAP 256u
#define ARGV_CAP 16u

static uint32_t semihost_call(uint32_t op, const void *block)
{
    uint32_t result;
    /* r0 = operation, r1 = parameter block; the host returns its result in r0. */
    __asm__ volatile("mov r0, %1\n\t"
                     "mov r1, %2\n\t"
                     "bkpt 0xAB\n\t"
                     "mov %0, r0"
                     : "=r"(result)
                     : "r"(op), "r"(block)
                     : "r0", "r1", "memory");
    return result;
}

static uint32_t cstr_len(const char *text)
{
    uint32_t n = 0u;
    while (text[n] != '\0') {
        ++n;
    }
    return n;
}

void mrobs_semihost_write0(const char *text)
{
    (void)semihost_call(SYS_WRITE0, (text != NULL) ? text : "(null)");
}

void mrobs_semihost_writec(char c)
{
    (void)semihost_call(SYS_WRITEC, &c);
}

void mrobs_semihost_write_u32(uint32_t value)
{
    char digits[11];
    uint32_t i = sizeof digits - 1u;
    digits[i] = '\0';
    do {
        --i;
        digits[i] = (char)('0' + (char)(value % 10u));
        value /= 10u;
    } while ((value != 0u) && (i > 0u));
    mrobs_semihost_write0(&digits[i]);
}

void mrobs_semihost_write_i32(int32_t value)
{
    if (value < 0) {
        mrobs_semihost_writec('-');
        /* Two's complement magnitude, also right for INT32_MIN. */
        mrobs_semihost_write_u32(0u - (uint32_t)value);
    } else {
        mrobs_semihost_write_u32((uint32_t)value);
    }
}

void mrobs_semihost_write_hex32(uint32_t value)
{
    static const char hex[] = "0123456789abcdef";
    char text[11];
    text[0] = '0';
    text[1] = 'x';
    for (uint32_t i = 0u; i < 8u; ++i) {
        text[2u + i] = hex[(value >> (28u - 4u * i)) & 0xFu];
    }
    text[10] = '\0';
    mrobs_semihost_write0(text);
}

/* Print `frac` as exactly `decimals` digits with leading zeros. */
static void write_fraction(uint32_t frac, uint32_t decimals)
{
    char text[10];
    for (uint32_t i = 0u; i < decimals; ++i) {
        text[decimals - 1u - i] = (char)('0' + (char)(frac % 10u));
        frac /= 10u;
    }
    text[decimals] = '\0';
    mrobs_semihost_write0(text);
}

void mrobs_semihost_write_f32(float value, uint32_t decimals)
{
    static const uint32_t pow10[10] = {1u,      10u,      100u,      1000u,      10000u,
                                       100000u, 1000000u, 10000000u, 100000000u, 1000000000u};
    if (isnan(value)) {
        mrobs_semihost_write0("nan");
        return;
    }
    if (value < 0.0f) {
        mrobs_semihost_writec('-');
        value = -value;
    }
    if (isinf(value)) {
        mrobs_semihost_write0("inf");
        return;
    }
    if (decimals > 9u) {
        decimals = 9u;
    }
    if ((value >= 1e9f) || ((value < 1e-4f) && (value > 0.0f))) {
        /* Scientific: scale into [1, 10) in at most 39 + 45 steps (float range). */
        int32_t exponent = 0;
        for (uint32_t i = 0u; (i < 40u) && (value >= 10.0f); ++i) {
            value /= 10.0f;
            ++exponent;
        }
        for (uint32_t i = 0u; (i < 46u) && (value < 1.0f); ++i) {
            value *= 10.0f;
            --exponent;
        }
        uint32_t scaled = (uint32_t)(value * 1000000.0f + 0.5f); /* 7 significant digits */
        if (scaled >= 10000000u) {
            scaled /= 10u;
            ++exponent;
        }
        mrobs_semihost_write_u32(scaled / 1000000u);
        mrobs_semihost_writec('.');
        write_fraction(scaled % 1000000u, 6u);
        mrobs_semihost_writec('e');
        mrobs_semihost_writec((exponent < 0) ? '-' : '+');
        mrobs_semihost_write_u32((exponent < 0) ? (uint32_t)(-exponent) : (uint32_t)exponent);
        return;
    }
    uint32_t whole = (uint32_t)value;
    float rest = value - (float)whole;
    uint32_t frac = (uint32_t)(rest * (float)pow10[decimals] + 0.5f);
    if (frac >= pow10[decimals]) { /* rounding carried into the integer part */
        frac -= pow10[decimals];
        ++whole;
    }
    mrobs_semihost_write_u32(whole);
    if (decimals > 0u) {
        mrobs_semihost_writec('.');
        write_fraction(frac, decimals);
    }
}

void mrobs_semihost_exit(uint32_t code)
{
    const uint32_t block[2] = {ADP_STOPPED_APPLICATION_EXIT, code};
    (void)semihost_call(SYS_EXIT_EXTENDED, block);
    /* Not reached under QEMU; on a debugger-less target, stop here. */
    for (;;) {
        __asm__ volatile("bkpt 0x00");
    }
}

int32_t mrobs_semihost_open(const char *path, uint32_t mode)
{
    if (path == NULL) {
        return -1;
    }
    const uint32_t block[3] = {(uint32_t)(uintptr_t)path, mode, cstr_len(path)};
    return (int32_t)semihost_call(SYS_OPEN, block);
}

int32_t mrobs_semihost_close(int32_t handle)
{
    const uint32_t block[1] = {(uint32_t)handle};
    return (semihost_call(SYS_CLOSE, block) == 0u) ? 0 : -1;
}

int32_t mrobs_semihost_flen(int32_t handle)
{
    const uint32_t block[1] = {(uint32_t)handle};
    return (int32_t)semihost_call(SYS_FLEN, block);
}

int32_t mrobs_semihost_read(int32_t handle, void *buf, uint32_t len_bytes)
{
    if ((handle < 0) || ((buf == NULL) && (len_bytes > 0u)) || (len_bytes > (uint32_t)INT32_MAX)) {
        return -1;
    }
    const uint32_t block[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, len_bytes};
    /* SYS_READ returns the number of bytes NOT read. */
    const uint32_t not_read = semihost_call(SYS_READ, block);
    return (not_read > len_bytes) ? -1 : (int32_t)(len_bytes - not_read);
}

int32_t mrobs_semihost_write(int32_t handle, const void *buf, uint32_t len_bytes)
{
    if ((handle < 0) || ((buf == NULL) && (len_bytes > 0u)) || (len_bytes > (uint32_t)INT32_MAX)) {
        return -1;
    }
    const uint32_t block[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, len_bytes};
    const uint32_t not_written = semihost_call(SYS_WRITE, block);
    return (not_written > len_bytes) ? -1 : (int32_t)(len_bytes - not_written);
}

int32_t mrobs_semihost_read_file(const char *path, char *buf, uint32_t cap_bytes)
{
    if ((path == NULL) || (buf == NULL) || (cap_bytes == 0u)) {
        return -5;
    }
    const int32_t handle = mrobs_semihost_open(path, MROBS_SEMIHOST_MODE_RB);
    if (handle < 0) {
        return -1;
    }
    int32_t status;
    const int32_t len = mrobs_semihost_flen(handle);
    if (len < 0) {
        status = -2;
    } else if ((uint32_t)len >= cap_bytes) {
        status = -3;
    } else if (mrobs_semihost_read(handle, buf, (uint32_t)len) != len) {
        status = -4;
    } else {
        buf[len] = '\0';
        status = len;
    }
    (void)mrobs_semihost_close(handle);
    return status;
}

/* The command line is read once and split in place; the port is single-threaded. */
static char s_cmdline[CMDLINE_CAP];
static char s_words[CMDLINE_CAP];
static const char *s_argv[ARGV_CAP];
static uint32_t s_argc;
static uint32_t s_cmdline_state; /* 0 = not read yet, 1 = read */

static void load_cmdline(void)
{
    if (s_cmdline_state != 0u) {
        return;
    }
    s_cmdline_state = 1u;
    uint32_t block[2] = {(uint32_t)(uintptr_t)s_cmdline, CMDLINE_CAP};
    if ((semihost_call(SYS_GET_CMDLINE, block) != 0u) || (block[1] >= CMDLINE_CAP)) {
        s_cmdline[0] = '\0';
    }
    s_cmdline[CMDLINE_CAP - 1u] = '\0';
    uint32_t i = 0u;
    for (; (i < CMDLINE_CAP) && (s_cmdline[i] != '\0'); ++i) {
        s_words[i] = s_cmdline[i];
    }
    s_words[(i < CMDLINE_CAP) ? i : (CMDLINE_CAP - 1u)] = '\0';
    s_argc = 0u;
    uint32_t in_word = 0u;
    for (uint32_t k = 0u; (k < CMDLINE_CAP) && (s_words[k] != '\0'); ++k) {
        if (s_words[k] == ' ') {
            s_words[k] = '\0';
            in_word = 0u;
        } else if ((in_word == 0u) && (s_argc < ARGV_CAP)) {
            s_argv[s_argc] = &s_words[k];
            ++s_argc;
            in_word = 1u;
        } else {
            in_word = 1u;
        }
    }
}

const char *mrobs_semihost_cmdline(void)
{
    load_cmdline();
    return s_cmdline;
}

uint32_t mrobs_qemu_argc(void)
{
    load_cmdline();
    return s_argc;
}

const char *mrobs_qemu_argv(uint32_t index)
{
    load_cmdline();
    return (index < s_argc) ? s_argv[index] : NULL;
}
