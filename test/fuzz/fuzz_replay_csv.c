/*
 * libFuzzer target `replay_csv`: the CSV parser of tools/replay/replay.c (its main(), unchanged,
 * run in-process by fuzz_replay_shim.h) over arbitrary log files, with the linked gains/default.
 *
 * Input: a flags byte (bit 0: --cmd-applied), then the bytes of LOG.csv.
 *
 * Contract checked (replay.c header, the project's tool rules):
 *   - exit 0 or 1 only (2 is usage / I/O / gain-table, none of which the input can cause here);
 *   - a file with a NUL byte is refused (exit 1): it is not text, and a line cut at the NUL would
 *     drop data silently;
 *   - exit 1: exactly one stderr line "mrobs-replay: error: LOG:LINE: reason" with LINE inside the
 *     file, and no output file (neither EST.csv nor EST.csv.tmp is left);
 *   - exit 0: one summary line whose counts match the output; EST.csv is the header and one row
 *     per data row: the input is re-parsed here independently (header columns by name, fields
 *     split at commas and trimmed, strtod) and every output row must echo its row's t_s, have a
 *     finite |v| <= 1e6 (the core's state bound), v == 0 when INVALID, and never be VALID when its
 *     row's sprung or unsprung acceleration is NaN/Inf or beyond the table's accel limit; t_s
 *     strictly increasing with |dt - Ts| <= 10 % Ts.
 */
#include "fuzz_replay_shim.h"

#include <math.h>

#include "fuzz_common.h"

#define MAX_REF_FIELDS 300

/* Split one line (no '\n') at commas and trim blanks, as the documented format says. */
static int ref_split(char *line, char **f)
{
    int n = 0;
    size_t len = strlen(line);
    while (len > 0 && line[len - 1] == '\r') {
        line[--len] = '\0';
    }
    char *p = line;
    for (;;) {
        char *start = p;
        while (*p != ',' && *p != '\0') {
            ++p;
        }
        char *end = p;
        const int last = (*p == '\0');
        while (start < end && (*start == ' ' || *start == '\t')) {
            ++start;
        }
        while (end > start && (end[-1] == ' ' || end[-1] == '\t')) {
            --end;
        }
        *end = '\0';
        if (n == MAX_REF_FIELDS) {
            return -1;
        }
        f[n++] = start;
        if (last) {
            break;
        }
        ++p;
    }
    return n;
}

static int count_lines(const uint8_t *p, size_t n)
{
    int lines = 1;
    for (size_t i = 0; i < n; ++i) {
        lines += (p[i] == '\n');
    }
    return lines;
}

static void check_accepted(const uint8_t *csv, size_t n, const shim_result_t *res)
{
    const double Ts = (double)mrobs_gains_default.Ts_s;
    const float lim = mrobs_gains_default.accel_limit_mps2;
    char *in = malloc(n + 1u);
    char *out = malloc(res->out_len + 1u);
    char *fields[MAX_REF_FIELDS];
    int col_t = -1, col_as = -1, col_au = -1;
    unsigned long counts[3] = {0, 0, 0}, rows = 0, sum_rows = 0, sum_v = 0, sum_d = 0, sum_i = 0;
    if (in == NULL || out == NULL) {
        abort();
    }
    memcpy(in, csv, n);
    in[n] = '\0';
    memcpy(out, res->out, res->out_len + 1u);

    FUZZ_REQUIRE(strncmp(out, "t_s,v_rel_est_mps,status\n", 25) == 0, "output header '%.40s'", out);
    char *in_save = NULL, *out_save = NULL;
    char *line = strtok_r(in, "\n", &in_save); /* the header (blank lines never reach here) */
    FUZZ_REQUIRE(line != NULL, "accepted an empty file");
    const int nhead = ref_split(line, fields);
    FUZZ_REQUIRE(nhead > 0, "accepted a header of more than %d fields", MAX_REF_FIELDS);
    for (int k = 0; k < nhead; ++k) {
        if (strcmp(fields[k], "t_s") == 0) {
            col_t = k;
        } else if (strcmp(fields[k], "accel_sprung_mps2") == 0) {
            col_as = k;
        } else if (strcmp(fields[k], "accel_unsprung_mps2") == 0) {
            col_au = k;
        }
    }
    FUZZ_REQUIRE(col_t >= 0 && col_as >= 0 && col_au >= 0, "accepted a header without the required columns");

    char *orow = strtok_r(out + 25, "\n", &out_save);
    double t_prev = 0.0;
    while ((line = strtok_r(NULL, "\n", &in_save)) != NULL) {
        if (line[0] == '\0' || (line[0] == '\r' && line[1] == '\0')) {
            continue; /* trailing blank lines (strtok_r also merges "\n\n") */
        }
        const int nf = ref_split(line, fields);
        FUZZ_REQUIRE(nf == nhead, "accepted a row of %d fields under a header of %d", nf, nhead);
        FUZZ_REQUIRE(orow != NULL, "input row %lu has no output row", rows + 1u);
        /* the output row: t_s as written, v, status */
        char *c1 = strchr(orow, ',');
        FUZZ_REQUIRE(c1 != NULL, "output row '%s'", orow);
        char *c2 = strchr(c1 + 1, ',');
        FUZZ_REQUIRE(c2 != NULL, "output row '%s'", orow);
        *c1 = '\0';
        *c2 = '\0';
        FUZZ_REQUIRE(strcmp(orow, fields[col_t]) == 0, "output t_s '%s', input '%s'", orow, fields[col_t]);
        char *end = NULL;
        const double t = strtod(fields[col_t], &end);
        FUZZ_REQUIRE(end != fields[col_t] && *end == '\0' && isfinite(t), "accepted t_s '%s'", fields[col_t]);
        if (rows > 0) {
            FUZZ_REQUIRE(t > t_prev && fabs((t - t_prev) - Ts) <= 0.1 * Ts + 1e-15, "accepted dt %.9g",
                         t - t_prev);
        }
        t_prev = t;
        const double v = strtod(c1 + 1, &end);
        FUZZ_REQUIRE(end != c1 + 1 && *end == '\0' && isfinite(v) && fabs(v) <= 1e6, "output v '%s'", c1 + 1);
        const char *st = c2 + 1;
        int s;
        if (strcmp(st, "VALID") == 0) {
            s = 0;
        } else if (strcmp(st, "DEGRADED") == 0) {
            s = 1;
        } else {
            FUZZ_REQUIRE(strcmp(st, "INVALID") == 0, "output status '%s'", st);
            s = 2;
            FUZZ_REQUIRE(v == 0.0, "INVALID row with v = %.9g", v);
        }
        counts[s]++;
        /* the core sees the values as float (replay.c casts), and compares in float */
        const float as = (float)strtod(fields[col_as], NULL), au = (float)strtod(fields[col_au], NULL);
        if (!(fabsf(as) <= lim) || !(fabsf(au) <= lim)) {
            FUZZ_REQUIRE(s != 0, "row with accelerations '%s', '%s' reported VALID", fields[col_as],
                         fields[col_au]);
        }
        ++rows;
        orow = strtok_r(NULL, "\n", &out_save);
    }
    FUZZ_REQUIRE(orow == NULL, "output has more rows than the input (%lu)", rows);
    FUZZ_REQUIRE(shim_err_one_line(), "stderr on success: '%s'", shim_err);
    char fmt[700];
    snprintf(fmt, sizeof fmt, "mrobs-replay: %%lu rows -> %s: VALID %%lu, DEGRADED %%lu, INVALID %%lu",
             res->out_path);
    FUZZ_REQUIRE(sscanf(shim_err, fmt, &sum_rows, &sum_v, &sum_d, &sum_i) == 4, "summary '%s'", shim_err);
    FUZZ_REQUIRE(sum_rows == rows && sum_v == counts[0] && sum_d == counts[1] && sum_i == counts[2],
                 "summary '%s' vs %lu rows (%lu/%lu/%lu)", shim_err, rows, counts[0], counts[1], counts[2]);
    free(in);
    free(out);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    shim_result_t res;
    if (size < 1u) {
        return 0;
    }
    const uint8_t *csv = data + 1;
    const size_t n = size - 1u;
    shim_run(csv, n, NULL, 0u, data[0] & 1u, &res);
    FUZZ_REQUIRE(res.rc == 0 || res.rc == 1, "exit %d: %s", res.rc, shim_err);
    FUZZ_REQUIRE(!res.tmp_left, "EST.csv.tmp left behind (exit %d)", res.rc);
    if (res.rc == 1) {
        char prefix[600];
        unsigned long line_no = 0;
        const int plen = snprintf(prefix, sizeof prefix, "mrobs-replay: error: %s:", res.in_path);
        FUZZ_REQUIRE(res.out == NULL, "exit 1 but EST.csv written");
        FUZZ_REQUIRE(shim_err_one_line(), "not one line: '%s'", shim_err);
        FUZZ_REQUIRE(strncmp(shim_err, prefix, (size_t)plen) == 0, "message '%s'", shim_err);
        FUZZ_REQUIRE(sscanf(shim_err + plen, "%lu: ", &line_no) == 1, "no line number: '%s'", shim_err);
        FUZZ_REQUIRE(line_no >= 1u && line_no <= (unsigned long)count_lines(csv, n),
                     "line %lu of a %d-line file", line_no, count_lines(csv, n));
        const char *reason = strstr(shim_err + plen, ": ");
        FUZZ_REQUIRE(reason != NULL && reason[2] != '\n', "no reason: '%s'", shim_err);
    } else {
        FUZZ_REQUIRE(res.out != NULL, "exit 0 without EST.csv");
        /* a NUL byte is not text: the line holding it must be refused, not cut at the NUL */
        FUZZ_REQUIRE(memchr(csv, '\0', n) == NULL, "a file with a NUL byte at offset %ld was accepted",
                     (long)((const uint8_t *)memchr(csv, '\0', n) - csv));
        check_accepted(csv, n, &res);
    }
    free(res.out);
    return 0;
}
