/*
 * mrobs-fault-gainblob: the linked gains/default table as raw bytes (the gain_table.h layout, as
 * it sits in flash), corrupted for the fault campaign's "corrupted gain table at start" cases:
 *
 *   mrobs-fault-gainblob MODE OUT.bin      MODE: good | crc | nan
 *
 *   good  the table as linked (mrobs_table_check must accept it);
 *   crc   one bit of gain[0][1] flipped: the stored crc32 no longer matches (MROBS_ERR_CRC);
 *   nan   gain[0][1] = NaN and crc32 recomputed: only the finite-entries check can catch it
 *         (MROBS_ERR_NONFINITE).
 * Prints the core's verdict on the written bytes (mrobs_table_check); exit 0 when the verdict is
 * the one MODE is meant to produce, 1 otherwise, 2 on usage or I/O errors. Built from the struct
 * itself, so it follows gain_table.h when its layout changes.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "mrobs/observer.h"
#include "mrobs_gains_default.h"

int main(int argc, char **argv)
{
    static mrobs_gain_table_t t;
    int32_t want;
    if (argc != 3) {
        fprintf(stderr, "usage: mrobs-fault-gainblob good|crc|nan OUT.bin\n");
        return 2;
    }
    memcpy(&t, &mrobs_gains_default, sizeof t);
    if (strcmp(argv[1], "good") == 0) {
        want = MROBS_OK;
    } else if (strcmp(argv[1], "crc") == 0) {
        unsigned char *b = (unsigned char *)&t.gain[0][1];
        b[1] ^= 0x04u;
        want = MROBS_ERR_CRC;
    } else if (strcmp(argv[1], "nan") == 0) {
        t.gain[0][1] = NAN;
        t.crc32 = mrobs_crc32(&t, (uint32_t)offsetof(mrobs_gain_table_t, crc32));
        want = MROBS_ERR_NONFINITE;
    } else {
        fprintf(stderr, "mrobs-fault-gainblob: error: mode '%s': want good, crc or nan\n", argv[1]);
        return 2;
    }
    FILE *f = fopen(argv[2], "wb");
    if (f == NULL || fwrite(&t, 1, sizeof t, f) != sizeof t || fclose(f) != 0) {
        fprintf(stderr, "mrobs-fault-gainblob: error: cannot write %s\n", argv[2]);
        return 2;
    }
    uint32_t off = 0u;
    const int32_t got = mrobs_table_check(&t, &off);
    printf("mrobs-fault-gainblob: %s: %u bytes, mrobs_table_check -> %s (field offset %u)\n", argv[2],
           (unsigned)sizeof t, mrobs_error_name(got), (unsigned)off);
    return (got == want) ? 0 : 1;
}
