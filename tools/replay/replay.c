/*
 * mrobs-replay: run the observer core (host build) over a logged drive.
 *
 *   mrobs-replay --in LOG.csv --out EST.csv [--table FILE.bin] [--cmd-applied] [--flags]
 *
 * Input: a header row naming at least t_s, accel_sprung_mps2, accel_unsprung_mps2, current_cmd_A
 * (any order; other columns ignored; optional current_meas_A is used when present), then one
 * row per sample at the table's step Ts (1 ms): every row must have as many fields as the header,
 * t_s strictly increasing with |dt - Ts| <= 10 % Ts (a lost sample is a row of NaN, not a gap).
 * A sensor field may be nan/inf: the row is passed to the core with that channel flagged
 * invalid, so the status column shows it; nothing is dropped.
 * Command timing: by default row k's current_cmd_A is the command ISSUED at t_k (held over
 * [t_k, t_k+1), as host_sim writes it and an ECU logs it), so step k gets row k-1's command (row 0
 * its own) = the command in effect while row k's accelerations built up (observer.h).
 * --cmd-applied: the column already holds the command in effect over the interval ending at t_k.
 * Output: header t_s,v_rel_est_mps,status and one row per input row in the same order (t_s as
 * written in the input, v with 9 significant digits, status VALID/DEGRADED/INVALID), written to
 * EST.csv.tmp and renamed on success (a malformed file leaves no partial output). --flags adds two
 * columns: flags, the step's MROBS_F_* event bits (observer.h) as 0x-prefixed hex, and
 * gap_error_sd_mps, the predicted standard deviation of the error the last input gap left
 * (observer.h, "Settling after a gap").
 * Exit: 0 ok; 1 malformed input, with one line "mrobs-replay: error: FILE:LINE: reason"; 2 usage,
 * I/O or gain-table error. --table: raw mrobs_gain_table_t bytes (tools/replay/mrobs_replay.py
 * packs gains/<name>/design.json); default: the linked gains/default table.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mrobs/observer.h"

#ifdef MROBS_HAVE_DEFAULT_GAINS
#include "mrobs_gains_default.h"
#endif

#define MAX_LINE 8192
#define MAX_FIELDS 256

enum { COL_T, COL_AS, COL_AU, COL_CMD, COL_MEAS, N_COLS };
static const char *const COL_NAMES[N_COLS] = {"t_s", "accel_sprung_mps2", "accel_unsprung_mps2",
                                              "current_cmd_A", "current_meas_A"};

static int usage(void)
{
    fprintf(stderr, "usage: mrobs-replay --in LOG.csv --out EST.csv [--table FILE.bin] [--cmd-applied] [--flags]\n");
    return 2;
}

/* fgets() with a NUL check: a NUL byte would silently cut the line there (fgets keeps reading
 * past it, every string function stops at it), so a file containing one is not text and is
 * refused. Returns the line (like fgets), or NULL at end of file; *nul is set when the line read
 * holds a NUL byte before its end. */
static char *read_line(char *buf, int cap, FILE *f, int *nul)
{
    int n = 0;
    int c = EOF;
    *nul = 0;
    while (n < cap - 1 && (c = getc(f)) != EOF) {
        if (c == '\0') {
            *nul = 1;
        }
        buf[n++] = (char)c;
        if (c == '\n') {
            break;
        }
    }
    if (n == 0) {
        return NULL;
    }
    buf[n] = '\0';
    return buf;
}

/* Split line in place at commas; strips \r\n and surrounding blanks. Returns field count, or -1
 * if there are more than MAX_FIELDS. */
static int split(char *line, char **fields)
{
    int n = 0;
    char *p = line;
    size_t len = strlen(line);
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) {
        line[--len] = '\0';
    }
    for (;;) {
        char *end;
        char *start;
        if (n == MAX_FIELDS) {
            return -1;
        }
        start = p;
        while (*p != ',' && *p != '\0') {
            ++p;
        }
        end = p;
        while (start < end && (*start == ' ' || *start == '\t')) {
            ++start;
        }
        while (end > start && (end[-1] == ' ' || end[-1] == '\t')) {
            --end;
        }
        fields[n++] = start;
        if (*p == '\0') {
            *end = '\0';
            break;
        }
        *end = '\0';
        ++p;
    }
    return n;
}

/* A number, or nan/inf in any case (strtod accepts those). 0 ok, -1 not a number. */
static int parse_num(const char *s, double *v)
{
    char *end = NULL;
    if (*s == '\0') {
        return -1;
    }
    errno = 0;
    *v = strtod(s, &end);
    if (end == s || *end != '\0') {
        return -1;
    }
    return 0;
}

static const char *status_name(uint32_t s)
{
    return s == MROBS_STATUS_VALID ? "VALID" : (s == MROBS_STATUS_DEGRADED ? "DEGRADED" : "INVALID");
}

int main(int argc, char **argv)
{
    const char *in_path = NULL, *out_path = NULL, *table_path = NULL;
    static mrobs_gain_table_t loaded;
    const mrobs_gain_table_t *table = NULL;
    static char line[MAX_LINE + 2];
    char *fields[MAX_FIELDS];
    int col[N_COLS];
    char tmp_path[4096];
    FILE *in, *out;
    mrobs_observer_t obs;
    unsigned long line_no = 1, rows = 0, counts[3] = {0, 0, 0};
    int nhead, i, err, nul = 0;
    double t_prev = 0.0;
    unsigned long blank_line = 0;
    int cmd_applied = 0;
    int with_flags = 0;
    double cmd_prev = 0.0;

    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--in") == 0 && i + 1 < argc) {
            in_path = argv[++i];
        } else if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            out_path = argv[++i];
        } else if (strcmp(argv[i], "--table") == 0 && i + 1 < argc) {
            table_path = argv[++i];
        } else if (strcmp(argv[i], "--cmd-applied") == 0) {
            cmd_applied = 1;
        } else if (strcmp(argv[i], "--flags") == 0) {
            with_flags = 1;
        } else {
            return usage();
        }
    }
    if (in_path == NULL || out_path == NULL) {
        return usage();
    }
#ifdef MROBS_HAVE_DEFAULT_GAINS
    table = &mrobs_gains_default;
#endif
    if (table_path != NULL) {
        FILE *tf = fopen(table_path, "rb");
        size_t got = (tf != NULL) ? fread(&loaded, 1u, sizeof loaded, tf) : 0u;
        int extra = (tf != NULL) ? fgetc(tf) : EOF;
        if (tf != NULL) {
            fclose(tf);
        }
        if (got != sizeof loaded || extra != EOF) {
            fprintf(stderr, "mrobs-replay: error: %s: not a %u-byte gain table\n", table_path,
                    (unsigned)sizeof loaded);
            return 2;
        }
        table = &loaded;
    }
    if (table == NULL) {
        fprintf(stderr, "mrobs-replay: error: no gain table: gains/default was not built; pass --table\n");
        return 2;
    }
    {
        uint32_t off = 0;
        err = mrobs_table_check(table, &off);
        if (err != MROBS_OK) {
            fprintf(stderr, "mrobs-replay: error: %s: gain table refused: %s at byte offset %u\n",
                    table_path ? table_path : "gains/default", mrobs_error_name(err), (unsigned)off);
            return 2;
        }
    }
    (void)mrobs_observer_init(&obs, table);

    in = fopen(in_path, "r");
    if (in == NULL) {
        fprintf(stderr, "mrobs-replay: error: %s: %s\n", in_path, strerror(errno));
        return 2;
    }
    if (read_line(line, (int)sizeof line, in, &nul) == NULL) {
        fprintf(stderr, "mrobs-replay: error: %s:1: empty file (want a header row)\n", in_path);
        fclose(in);
        return 1;
    }
    if (nul) {
        fprintf(stderr, "mrobs-replay: error: %s:1: NUL byte in the header (not a text file)\n", in_path);
        fclose(in);
        return 1;
    }
    if (strchr(line, '\n') == NULL && !feof(in)) {
        fprintf(stderr, "mrobs-replay: error: %s:1: header longer than %d characters\n", in_path, MAX_LINE);
        fclose(in);
        return 1;
    }
    nhead = split(line, fields);
    for (i = 0; i < N_COLS; ++i) {
        int k;
        col[i] = -1;
        for (k = 0; k < nhead; ++k) {
            if (strcmp(fields[k], COL_NAMES[i]) == 0) {
                col[i] = k;
            }
        }
        if (col[i] < 0 && i != COL_MEAS) {
            fprintf(stderr, "mrobs-replay: error: %s:1: missing column '%s' in the header\n", in_path,
                    COL_NAMES[i]);
            fclose(in);
            return 1;
        }
    }
    snprintf(tmp_path, sizeof tmp_path, "%s.tmp", out_path);
    out = fopen(tmp_path, "w");
    if (out == NULL) {
        fprintf(stderr, "mrobs-replay: error: %s: %s\n", tmp_path, strerror(errno));
        fclose(in);
        return 2;
    }
    fprintf(out, with_flags ? "t_s,v_rel_est_mps,status,flags,gap_error_sd_mps\n" : "t_s,v_rel_est_mps,status\n");

#define MALFORMED(...)                                                                             \
    do {                                                                                           \
        fprintf(stderr, "mrobs-replay: error: %s:%lu: ", in_path, line_no);                        \
        fprintf(stderr, __VA_ARGS__);                                                              \
        fputc('\n', stderr);                                                                       \
        fclose(in);                                                                                \
        fclose(out);                                                                               \
        remove(tmp_path);                                                                          \
        return 1;                                                                                  \
    } while (0)

    while (read_line(line, (int)sizeof line, in, &nul) != NULL) {
        double v[N_COLS];
        mrobs_input_t s;
        mrobs_output_t o;
        int nf;
        ++line_no;
        if (nul) {
            MALFORMED("NUL byte in the line (not a text file)");
        }
        if (strchr(line, '\n') == NULL && !feof(in)) {
            MALFORMED("line longer than %d characters", MAX_LINE);
        }
        if (line[0] == '\n' || (line[0] == '\r' && line[1] == '\n')) {
            if (blank_line == 0) {
                blank_line = line_no; /* fine at the end of the file only */
            }
            continue;
        }
        if (blank_line != 0) {
            line_no = blank_line;
            MALFORMED("empty line inside the data");
        }
        nf = split(line, fields);
        if (nf != nhead) {
            MALFORMED("%d fields, the header has %d", nf < 0 ? MAX_FIELDS : nf, nhead);
        }
        for (i = 0; i < N_COLS; ++i) {
            if (col[i] < 0) {
                v[i] = NAN;
                continue;
            }
            if (parse_num(fields[col[i]], &v[i]) != 0) {
                MALFORMED("column '%s': '%.40s' is not a number", COL_NAMES[i], fields[col[i]]);
            }
        }
        if (!isfinite(v[COL_T])) {
            MALFORMED("t_s '%.40s' is not a finite time", fields[col[COL_T]]);
        }
        if (rows > 0) {
            const double dt = v[COL_T] - t_prev;
            if (!(dt > 0.0)) {
                MALFORMED("t_s %.9g does not increase (previous %.9g)", v[COL_T], t_prev);
            }
            if (fabs(dt - (double)table->Ts_s) > 0.1 * (double)table->Ts_s) {
                MALFORMED("irregular time step %.6g s (the observer runs at Ts = %.6g s; write a NaN row "
                          "for a lost sample)", dt, (double)table->Ts_s);
            }
        }
        t_prev = v[COL_T];
        {
            /* the command in effect over (t_{k-1}, t_k]: the previous row's issued command */
            const double issued = v[COL_CMD];
            if (!cmd_applied) {
                v[COL_CMD] = (rows == 0) ? issued : cmd_prev;
            }
            cmd_prev = issued;
        }
        s.accel_sprung_mps2 = (float)v[COL_AS];
        s.accel_unsprung_mps2 = (float)v[COL_AU];
        s.current_cmd_A = (float)v[COL_CMD];
        s.current_meas_A = (float)v[COL_MEAS];
        s.valid_flags = (isnan(v[COL_AS]) ? 0u : MROBS_IN_SPRUNG_OK) |
                        (isnan(v[COL_AU]) ? 0u : MROBS_IN_UNSPRUNG_OK) |
                        (isnan(v[COL_CMD]) ? 0u : MROBS_IN_CMD_OK) |
                        ((col[COL_MEAS] >= 0 && !isnan(v[COL_MEAS])) ? MROBS_IN_MEAS_OK : 0u);
        (void)mrobs_observer_step(&obs, &s, &o);
        counts[o.status]++;
        if (with_flags) {
            fprintf(out, "%s,%.9g,%s,0x%04X,%.6g\n", fields[col[COL_T]], (double)o.v_rel_mps,
                    status_name(o.status), (unsigned)o.flags, (double)o.gap_error_sd_mps);
        } else {
            fprintf(out, "%s,%.9g,%s\n", fields[col[COL_T]], (double)o.v_rel_mps, status_name(o.status));
        }
        ++rows;
    }
    if (ferror(in)) {
        MALFORMED("read error");
    }
    fclose(in);
    if (fclose(out) != 0 || rename(tmp_path, out_path) != 0) {
        fprintf(stderr, "mrobs-replay: error: %s: cannot write: %s\n", out_path, strerror(errno));
        remove(tmp_path);
        return 2;
    }
    fprintf(stderr, "mrobs-replay: %lu rows -> %s: VALID %lu, DEGRADED %lu, INVALID %lu (gains CRC 0x%08X)\n",
            rows, out_path, counts[0], counts[1], counts[2], (unsigned)table->crc32);
    return 0;
}
