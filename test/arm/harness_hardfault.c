/* Harness self-test: a deliberately faulting image. UDF is permanently undefined, so the
 * UsageFault (not enabled) escalates to HardFault; the port's handler exits with 250. The
 * meta-test arm.harness.hardfault_propagates asserts exit code 250 and the HardFault report. */
#include "mrobs/qemu_mps2.h"

int main(void)
{
    mrobs_semihost_write0("harness_hardfault: executing UDF #0\n");
    __asm__ volatile("udf #0");
    mrobs_semihost_write0("harness_hardfault: FAIL: still running after UDF\n");
    return 0;
}
