/* LD_PRELOAD shim for the allocation test: counts malloc/calloc/realloc calls of a process and,
 * at exit, writes "<comm> <malloc> <calloc> <realloc>" to $MROBS_MALLOC_COUNT_DIR/<comm>.<pid>.
 * calloc is counted through a bootstrap buffer (dlsym itself may call calloc). Test-only tool. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static unsigned long n_malloc, n_calloc, n_realloc;
static void *(*real_malloc)(size_t);
static void *(*real_calloc)(size_t, size_t);
static void *(*real_realloc)(void *, size_t);
static char boot[4096];
static size_t boot_used;
static int resolving;

static void resolve(void)
{
    if (real_malloc || resolving) return;
    resolving = 1;
    real_malloc = (void *(*)(size_t))dlsym(RTLD_NEXT, "malloc");
    real_calloc = (void *(*)(size_t, size_t))dlsym(RTLD_NEXT, "calloc");
    real_realloc = (void *(*)(void *, size_t))dlsym(RTLD_NEXT, "realloc");
    resolving = 0;
}

void *malloc(size_t s)
{
    resolve();
    n_malloc++;
    return real_malloc(s);
}

void *calloc(size_t n, size_t s)
{
    if (!real_calloc) {
        resolve();
        if (!real_calloc) { /* called from dlsym: serve from the bootstrap buffer */
            const size_t need = (n * s + 15u) & ~(size_t)15u;
            if (boot_used + need > sizeof boot) return NULL;
            void *p = boot + boot_used;
            boot_used += need;
            memset(p, 0, need);
            return p;
        }
    }
    n_calloc++;
    return real_calloc(n, s);
}

void *realloc(void *p, size_t s)
{
    resolve();
    n_realloc++;
    return real_realloc(p, s);
}

void free(void *p)
{
    static void (*real_free)(void *);
    if ((char *)p >= boot && (char *)p < boot + sizeof boot) return;
    if (!real_free) real_free = (void (*)(void *))dlsym(RTLD_NEXT, "free");
    real_free(p);
}

__attribute__((destructor)) static void report(void)
{
    const char *dir = getenv("MROBS_MALLOC_COUNT_DIR");
    char comm[64] = "unknown", path[512];
    FILE *f = fopen("/proc/self/comm", "r");
    if (f) {
        if (fgets(comm, sizeof comm, f)) comm[strcspn(comm, "\n")] = '\0';
        fclose(f);
    }
    if (!dir) return;
    snprintf(path, sizeof path, "%s/%s.%ld", dir, comm, (long)getpid());
    const unsigned long m = n_malloc, c = n_calloc, r = n_realloc; /* before fopen allocates */
    f = fopen(path, "w");
    if (!f) return;
    fprintf(f, "%s %lu %lu %lu\n", comm, m, c, r);
    fclose(f);
}
