/*
 * Runs tools/replay/replay.c's main() in-process for the fuzz targets, unchanged: the file is
 * #included here with main renamed, and its stderr writes (fprintf/fputc to stderr) captured in a
 * buffer so that a target can check the one-line-reason contract; writes to other streams (the
 * output CSV) go through untouched. Inputs and outputs are files in a private directory under
 * /dev/shm (tmpfs; /tmp if there is none), removed at exit.
 *
 * Include this in exactly one translation unit, before anything that includes <stdio.h>.
 */
#ifndef MROBS_FUZZ_REPLAY_SHIM_H
#define MROBS_FUZZ_REPLAY_SHIM_H

#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char shim_err[4096];
static size_t shim_err_len;

static int shim_fprintf(FILE *f, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int shim_fprintf(FILE *f, const char *fmt, ...)
{
    va_list ap;
    int n;
    va_start(ap, fmt);
    if (f == stderr) {
        const size_t room = sizeof shim_err - shim_err_len;
        n = vsnprintf(shim_err + shim_err_len, room, fmt, ap);
        if (n > 0) {
            shim_err_len += ((size_t)n < room) ? (size_t)n : room - 1u;
        }
    } else {
        n = vfprintf(f, fmt, ap);
    }
    va_end(ap);
    return n;
}

static int shim_fputc(int c, FILE *f)
{
    if (f == stderr) {
        if (shim_err_len + 1u < sizeof shim_err) {
            shim_err[shim_err_len++] = (char)c;
            shim_err[shim_err_len] = '\0';
        }
        return c;
    }
    return fputc(c, f);
}

#define main mrobs_replay_main
#define fprintf shim_fprintf
#define fputc shim_fputc
#include "replay.c"
#undef main
#undef fprintf
#undef fputc

static char shim_dir[256];

static void shim_cleanup(void)
{
    char p[512];
    static const char *const names[] = {"in.csv", "out.csv", "out.csv.tmp", "table.bin"};
    if (shim_dir[0] == '\0') {
        return;
    }
    for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
        snprintf(p, sizeof p, "%s/%s", shim_dir, names[i]);
        (void)unlink(p);
    }
    (void)rmdir(shim_dir);
}

static void shim_path(char *buf, size_t n, const char *name)
{
    if (shim_dir[0] == '\0') {
        const char *base = (access("/dev/shm", W_OK) == 0) ? "/dev/shm" : "/tmp";
        snprintf(shim_dir, sizeof shim_dir, "%s/mrobs-fuzz-XXXXXX", base);
        if (mkdtemp(shim_dir) == NULL) {
            perror("mrobs-fuzz: mkdtemp");
            abort();
        }
        atexit(shim_cleanup);
    }
    snprintf(buf, n, "%s/%s", shim_dir, name);
}

static void shim_write(const char *path, const uint8_t *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (f == NULL || (n > 0u && fwrite(data, 1u, n, f) != n) || fclose(f) != 0) {
        perror("mrobs-fuzz: cannot write a scratch file");
        abort();
    }
}

/* Read a whole file into a malloc'ed NUL-terminated buffer; NULL if it does not exist. */
static char *shim_read(const char *path, size_t *n_out)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    size_t cap = 4096, n = 0, got;
    if (f == NULL) {
        return NULL;
    }
    buf = malloc(cap + 1u);
    while (buf != NULL && (got = fread(buf + n, 1u, cap - n, f)) > 0u) {
        n += got;
        if (n == cap) {
            cap *= 2u;
            buf = realloc(buf, cap + 1u);
        }
    }
    fclose(f);
    if (buf == NULL) {
        abort();
    }
    buf[n] = '\0';
    *n_out = n;
    return buf;
}

typedef struct shim_result {
    int rc;
    char *out; /* output CSV (malloc'ed) or NULL if no output file exists */
    size_t out_len;
    int tmp_left; /* 1 if EST.csv.tmp was left behind */
    char in_path[512];
    char out_path[512];
} shim_result_t;

/* Run mrobs-replay --in <csv> --out <dir>/out.csv [--table <table>] [--cmd-applied].
 * table == NULL: the linked gains/default. shim_err holds what it wrote to stderr. */
static void shim_run(const uint8_t *csv, size_t csv_len, const uint8_t *table, size_t table_len,
                     int cmd_applied, shim_result_t *res)
{
    char table_path[512], tmp_path_chk[600];
    char *argv[9];
    int argc = 0;
    memset(res, 0, sizeof *res);
    shim_path(res->in_path, sizeof res->in_path, "in.csv");
    shim_path(res->out_path, sizeof res->out_path, "out.csv");
    shim_path(table_path, sizeof table_path, "table.bin");
    shim_write(res->in_path, csv, csv_len);
    (void)unlink(res->out_path);
    argv[argc++] = "mrobs-replay";
    argv[argc++] = "--in";
    argv[argc++] = res->in_path;
    argv[argc++] = "--out";
    argv[argc++] = res->out_path;
    if (table != NULL) {
        shim_write(table_path, table, table_len);
        argv[argc++] = "--table";
        argv[argc++] = table_path;
    }
    if (cmd_applied) {
        argv[argc++] = "--cmd-applied";
    }
    argv[argc] = NULL;
    shim_err_len = 0u;
    shim_err[0] = '\0';
    res->rc = mrobs_replay_main(argc, argv);
    res->out = shim_read(res->out_path, &res->out_len);
    snprintf(tmp_path_chk, sizeof tmp_path_chk, "%s.tmp", res->out_path);
    res->tmp_left = (access(tmp_path_chk, F_OK) == 0);
    (void)unlink(res->out_path);
    (void)unlink(tmp_path_chk);
}

/* The captured stderr is exactly one line (one '\n', at the end). */
static int shim_err_one_line(void)
{
    const char *nl = strchr(shim_err, '\n');
    return shim_err_len > 0u && nl != NULL && nl[1] == '\0';
}

#endif /* MROBS_FUZZ_REPLAY_SHIM_H */
