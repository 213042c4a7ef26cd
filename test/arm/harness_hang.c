/* Harness self-test: an image that never exits. The runner must kill QEMU at its wall-clock
 * limit and return 124 (meta-test arm.harness.timeout_propagates). */
#include "mrobs/qemu_mps2.h"

int main(void)
{
    mrobs_semihost_write0("harness_hang: spinning forever\n");
    for (;;) {
        __asm__ volatile("nop");
    }
}
