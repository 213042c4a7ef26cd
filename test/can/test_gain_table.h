/* A valid gain table for application tests (quarter-car numbers of the shared observer notes). */
#ifndef MROBS_TEST_GAIN_TABLE_H
#define MROBS_TEST_GAIN_TABLE_H
#include "mrobs/gain_table.h"
/* Fill *t with a table the core accepts (CRC set). invalid_after_samples = 20. */
void test_gain_table_make(mrobs_gain_table_t *t);
/* Recompute the CRC after editing a field. */
void test_gain_table_seal(mrobs_gain_table_t *t);
#endif
