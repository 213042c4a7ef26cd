/* Minimal test helpers: CHECK records a failure with file:line and continues. Output goes to
 * stdout on the host and to semihosting (QEMU stderr) on the Cortex-M4F image. */
#ifndef MROBS_TEST_CHECK_H
#define MROBS_TEST_CHECK_H

#ifdef __cplusplus
extern "C" {
#endif

extern int g_failures;
extern int g_checks;

/* printf-like, one line of at most 511 characters. */
void test_printf(const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 1, 2)))
#endif
    ;

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        ++g_checks;                                                                                \
        if (!(cond)) {                                                                             \
            ++g_failures;                                                                          \
            test_printf("%s:%d: CHECK(%s) failed: ", __FILE__, __LINE__, #cond);                   \
            test_printf(__VA_ARGS__);                                                              \
            test_printf("\n");                                                                     \
        }                                                                                          \
    } while (0)

#ifdef __cplusplus
}
#endif

#endif
