/* test_printf: stdout on the host, semihosting on the QEMU Cortex-M4F image. */
#include <stdarg.h>
#include <stdio.h>

#include "check.h"

#ifdef __arm__
#include "mrobs/qemu_mps2.h"
#endif

void test_printf(const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
#ifdef __arm__
    mrobs_semihost_write0(buf);
#else
    (void)fputs(buf, stdout);
    (void)fflush(stdout);
#endif
}
