/* Harness self-test: a deliberately failing image. main returns 3; the meta-test
 * arm.harness.fail_rc3_propagates asserts that the runner's exit code is exactly 3. */
#include "mrobs/qemu_mps2.h"

int main(void)
{
    mrobs_semihost_write0("harness_fail_rc3: deliberately returning 3\n");
    return 3;
}
