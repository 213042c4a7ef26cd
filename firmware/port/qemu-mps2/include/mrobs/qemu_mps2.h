/*
 * mrobs test port for qemu-system-arm -M mps2-an386 (Cortex-M4F): exit codes and the Arm
 * semihosting layer (BKPT 0xAB, "Semihosting for AArch32 and AArch64", v2.0).
 *
 * A test image is a normal C99 program with `int main(void)`. The port's Reset_Handler enables
 * the FPU, initialises .data/.bss, runs main and exits QEMU with main's return value, which the
 * runner (tools/qemu/run_arm_image.py) hands to ctest. Faults exit with the codes below.
 *
 * Output goes to QEMU's stderr (SYS_WRITE0/SYS_WRITEC); host files are opened relative to the
 * directory QEMU runs in (the runner uses the test's working directory); absolute paths work.
 * This is test/benchmark infrastructure: it is not linked into production firmware images.
 */
#ifndef MROBS_QEMU_MPS2_H
#define MROBS_QEMU_MPS2_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Exit codes the port itself produces (main's own codes should stay within 0..127). */
#define MROBS_QEMU_EXIT_HARDFAULT 250u      /* HardFault, incl. escalated Bus/Usage/MemManage faults */
#define MROBS_QEMU_EXIT_FAULT 251u          /* MemManage/BusFault/UsageFault handler (if enabled) */
#define MROBS_QEMU_EXIT_NMI 252u            /* NMI */
#define MROBS_QEMU_EXIT_UNEXPECTED_IRQ 253u /* an exception/interrupt with no handler */
#define MROBS_QEMU_EXIT_BAD_MAIN_RC 254u    /* main returned < 0 or > 249 (would be truncated) */

/* SYS_OPEN modes (ISO C fopen modes, semihosting numbering). */
#define MROBS_SEMIHOST_MODE_R 0u  /* "r"  */
#define MROBS_SEMIHOST_MODE_RB 1u /* "rb" */
#define MROBS_SEMIHOST_MODE_W 4u  /* "w"  */
#define MROBS_SEMIHOST_MODE_WB 5u /* "wb" */

/* Print a NUL-terminated string (SYS_WRITE0). NULL prints "(null)". */
void mrobs_semihost_write0(const char *text);

/* Print one character (SYS_WRITEC). */
void mrobs_semihost_writec(char c);

/* Print an unsigned / signed decimal integer, or 0x%08x hex. */
void mrobs_semihost_write_u32(uint32_t value);
void mrobs_semihost_write_i32(int32_t value);
void mrobs_semihost_write_hex32(uint32_t value);

/*
 * Print a float: fixed point with `decimals` digits (0..9, larger values are clamped to 9) for
 * 1e-4 <= |value| < 1e9 (and 0), otherwise scientific d.ddddddde+XX. NaN/Inf print "nan"/"inf"/
 * "-inf". Rounds to nearest; no heap, no libc printf.
 */
void mrobs_semihost_write_f32(float value, uint32_t decimals);

/*
 * Exit QEMU with `code` (SYS_EXIT_EXTENDED, 0x20, reason ADP_Stopped_ApplicationExit): QEMU's
 * process exit status is `code` (the OS keeps the low 8 bits). Never returns.
 */
void mrobs_semihost_exit(uint32_t code) __attribute__((noreturn));

/*
 * Open a host file (SYS_OPEN). `path` NUL-terminated, `mode` one of MROBS_SEMIHOST_MODE_*.
 * Returns a non-negative handle, or -1 if the host could not open it (or path is NULL).
 */
int32_t mrobs_semihost_open(const char *path, uint32_t mode);

/* Close a handle (SYS_CLOSE). Returns 0 on success, -1 on failure. */
int32_t mrobs_semihost_close(int32_t handle);

/* Length in bytes of an open file (SYS_FLEN), or -1 on failure. */
int32_t mrobs_semihost_flen(int32_t handle);

/*
 * Read up to `len_bytes` into `buf` (SYS_READ). Returns the number of bytes read (0 at end of
 * file), or -1 on bad arguments (buf NULL with len_bytes > 0, handle < 0).
 */
int32_t mrobs_semihost_read(int32_t handle, void *buf, uint32_t len_bytes);

/* Write `len_bytes` from `buf` (SYS_WRITE). Returns bytes written, or -1 on bad arguments. */
int32_t mrobs_semihost_write(int32_t handle, const void *buf, uint32_t len_bytes);

/*
 * Read a whole host file into buf[0..cap_bytes-1] and NUL-terminate it (so cap_bytes must be
 * at least length + 1). Returns the file length in bytes, or:
 *   -1 cannot open, -2 cannot get the length, -3 file does not fit, -4 short read, -5 bad args.
 */
int32_t mrobs_semihost_read_file(const char *path, char *buf, uint32_t cap_bytes);

/*
 * The image's command line (SYS_GET_CMDLINE): the runner passes the ELF name and the test's
 * ARGS, separated by single spaces. Returns "" if the host gives none. The string lives in a
 * static buffer (255 characters at most, longer lines are cut).
 */
const char *mrobs_semihost_cmdline(void);

/* Number of space-separated words of the command line (argv[0] is the image name). */
uint32_t mrobs_qemu_argc(void);

/* Word `index` of the command line, or NULL if index >= mrobs_qemu_argc(). */
const char *mrobs_qemu_argv(uint32_t index);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_QEMU_MPS2_H */
