/* What bench/fmu_replay.c and bench/floor_replay.c share: reading the coupled run's CSV, the
 * clock, and how they fail. A header rather than a library: each is one small program. */
#define _POSIX_C_SOURCE 200809L
#ifndef REPLAY_PROGRAM
#define REPLAY_PROGRAM "replay"
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fputs(REPLAY_PROGRAM ": ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

static char *slurp(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) die("cannot open %s", path);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (!b || fread(b, 1, (size_t)n, f) != (size_t)n) die("cannot read %s", path);
    b[n] = 0;
    fclose(f);
    if (len) *len = (size_t)n;
    return b;
}

/* ---- the CSV: a header of names, then one row per t_n ---- */
static char **columns;
static int ncols;
static long nrows;
static double *table; /* nrows x ncols */

static void read_csv(const char *path) {
    size_t len;
    char *b = slurp(path, &len), *p = b;
    char *eol = strchr(p, '\n');
    if (!eol) die("%s: no header", path);
    *eol = 0;
    for (char *c = p;; c++) {
        if (*c == ',' || *c == 0 || *c == '\r') ncols++;
        if (*c == 0 || *c == '\r') break;
    }
    columns = calloc((size_t)ncols, sizeof *columns);
    int k = 0;
    for (char *c = strtok(p, ",\r"); c && k < ncols; c = strtok(0, ",\r")) {
        size_t l = strlen(c);
        if (l >= 2 && c[0] == '"' && c[l - 1] == '"') { c[l - 1] = 0; c++; }
        columns[k++] = c;
    }
    p = eol + 1;
    long rows = 0;
    for (char *q = p; *q; q++) rows += *q == '\n';
    table = malloc(sizeof(double) * (size_t)(rows + 1) * (size_t)ncols);
    while (*p) {
        for (int j = 0; j < ncols; j++) {
            char *e;
            double x = strtod(p, &e);
            if (e == p) die("%s: row %ld, column %s is not a number", path, nrows + 2, columns[j]);
            table[nrows * ncols + j] = x;
            p = e + (*e == ',');
        }
        while (*p == '\r' || *p == '\n') p++;
        nrows++;
    }
}

static int column(const char *name) {
    for (int j = 0; j < ncols; j++)
        if (!strcmp(columns[j], name)) return j;
    return -1;
}

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

