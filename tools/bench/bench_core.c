/*
 * mrobs-bench-core: host throughput of the observer core (one thread), over a golden trace.
 *
 *   mrobs-bench-core [--table FILE.bin] [--repeat N] TRACE.in   (test/golden/golden_trace.h)
 *
 * Loads the trace's inputs into memory, then times N passes of init + one mrobs_observer_step per
 * sample (process CPU time, best of 5 rounds; input construction included, file I/O not) and
 * prints one line: steps, seconds, steps per second, and the time one hour of 1 kHz data takes.
 * The v outputs are summed into a checksum that is printed, so the loop cannot be optimised away.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mrobs/observer.h"

#ifdef MROBS_HAVE_DEFAULT_GAINS
#include "mrobs_gains_default.h"
#endif

int main(int argc, char **argv)
{
    static mrobs_gain_table_t loaded;
    const mrobs_gain_table_t *table = NULL;
    const char *trace = NULL;
    unsigned repeat = 20, n, k, rep;
    float *rows;
    unsigned char hdr[32];
    FILE *f;
    struct timespec t0, t1;
    double secs, best, checksum = 0.0;
    unsigned round_;
    int i;
#ifdef MROBS_HAVE_DEFAULT_GAINS
    table = &mrobs_gains_default;
#endif
    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--table") == 0 && i + 1 < argc) {
            FILE *tf = fopen(argv[++i], "rb");
            if (tf == NULL || fread(&loaded, 1, sizeof loaded, tf) != sizeof loaded) {
                fprintf(stderr, "mrobs-bench-core: error: %s: cannot read a gain table\n", argv[i]);
                return 2;
            }
            fclose(tf);
            table = &loaded;
        } else if (strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) {
            repeat = (unsigned)strtoul(argv[++i], NULL, 10);
        } else {
            trace = argv[i];
        }
    }
    if (trace == NULL || table == NULL || repeat == 0) {
        fprintf(stderr, "usage: mrobs-bench-core [--table FILE.bin] [--repeat N] TRACE.in\n");
        return 2;
    }
    f = fopen(trace, "rb");
    if (f == NULL || fread(hdr, 1, 32, f) != 32 || memcmp(hdr, "MRGI0001", 8) != 0) {
        fprintf(stderr, "mrobs-bench-core: error: %s: not a golden trace\n", trace);
        return 2;
    }
    memcpy(&n, hdr + 8, 4);
    rows = malloc((size_t)n * 4u * sizeof(float));
    if (rows == NULL || fread(rows, sizeof(float) * 4u, n, f) != n) {
        fprintf(stderr, "mrobs-bench-core: error: %s: short trace\n", trace);
        return 2;
    }
    fclose(f);
    /* best of 5 rounds of `repeat` passes, CPU time of this process (the machine may be shared) */
    best = 1e30;
    for (round_ = 0; round_ < 5u; ++round_) {
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t0);
        for (rep = 0; rep < repeat; ++rep) {
            mrobs_observer_t obs;
            if (mrobs_observer_init(&obs, table) != MROBS_OK) {
                fprintf(stderr, "mrobs-bench-core: error: gain table refused\n");
                return 2;
            }
            for (k = 0; k < n; ++k) {
                mrobs_input_t in;
                mrobs_output_t out;
                in.accel_sprung_mps2 = rows[4u * k];
                in.accel_unsprung_mps2 = rows[4u * k + 1u];
                in.current_cmd_A = rows[4u * k + 2u];
                in.current_meas_A = 0.0f;
                in.valid_flags = MROBS_IN_REQUIRED;
                (void)mrobs_observer_step(&obs, &in, &out);
                checksum += (double)out.v_rel_mps;
            }
        }
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t1);
        secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        best = secs < best ? secs : best;
    }
    secs = best;
    printf("host throughput: %u steps in %.4f s = %.3g steps/s on one core (%.1f ns/step, best of 5 rounds, "
           "process CPU time); one hour of 1 kHz data (3.6e6 steps) in %.1f ms (checksum %.6g)\n",
           n * repeat, secs, (double)n * repeat / secs, 1e9 * secs / ((double)n * repeat),
           3.6e6 * secs / ((double)n * repeat) * 1e3, checksum);
    free(rows);
    return 0;
}
