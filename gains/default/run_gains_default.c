/* Test harness (host only): runs the firmware observer core with mrobs_gains_default over
 * samples read from stdin, one per line "accel_sprung_mps2 accel_unsprung_mps2 current_cmd_A",
 * and prints "v_rel_mps status" per sample. tools/synth's pytest compares it with the Python
 * reference of the step algorithm (tools/synth/synthlib/simcheck.py). Exit 2 on init failure. */
#include <stdio.h>

#include "mrobs/observer.h"
#include "mrobs_gains_default.h"

int main(void)
{
    mrobs_observer_t obs;
    mrobs_output_t out;
    float as;
    float au;
    float u;
    const int32_t rc = mrobs_observer_init(&obs, &mrobs_gains_default);
    if (rc != MROBS_OK) {
        fprintf(stderr, "mrobs_observer_init: %s\n", mrobs_error_name(rc));
        return 2;
    }
    while (scanf("%f %f %f", &as, &au, &u) == 3) {
        mrobs_input_t in;
        in.accel_sprung_mps2 = as;
        in.accel_unsprung_mps2 = au;
        in.current_cmd_A = u;
        in.current_meas_A = 0.0f;
        in.valid_flags = MROBS_IN_REQUIRED;
        (void)mrobs_observer_step(&obs, &in, &out);
        printf("%.9g %u\n", (double)out.v_rel_mps, (unsigned)out.status);
    }
    return 0;
}
