/*
 * Lockstep harness of the exported controller step.
 *
 *   lockstep INPUTS.csv [REPEATS]
 *
 * reads INPUTS.csv (one row per step k: k, t [s], the encoder readings q(k) (SSC_NQ) [m], the
 * reference window w(k+1) ... w(k+N) (SSC_N x SSC_NY, row-major) [m] and, for the PSD with
 * feedforward, its velocities and accelerations), runs ssc_step on every row in order from
 * ssc_init and writes the drive forces as CSV on stdout: k, u1 ... u<SSC_NU> [N]. With REPEATS
 * (>= 1), the whole sequence is run that many more times from ssc_reset and the time per step
 * (the mean of the fastest pass) is written on stderr. Exit status: 0, 1 (a step returned an
 * error, named on stderr), 2 (a bad input file or argument).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ssc.h"

#if SSC_KIND_GPC
#define WINDOWS 1
#else
#define WINDOWS 3
#endif
#define WSIZE (SSC_N * SSC_NY)
#define COLUMNS (2 + SSC_NQ + WINDOWS * WSIZE)

typedef struct {
    double k;
    double q[SSC_NQ];
    double w[WINDOWS][WSIZE];
} row_t;

/* Rows of the file into *rows (allocated); the number of rows, or -1 with a message. */
static long read_rows(const char *path, row_t **rows) {
    FILE *f = fopen(path, "r");
    static char line[1 << 16];
    long n = 0, cap = 1024;
    if (f == NULL) {
        fprintf(stderr, "lockstep: %s: cannot open\n", path);
        return -1;
    }
    *rows = malloc((size_t)cap * sizeof(row_t));
    if (*rows == NULL || fgets(line, sizeof(line), f) == NULL) { /* the header */
        fprintf(stderr, "lockstep: %s: empty file\n", path);
        fclose(f);
        return -1;
    }
    while (fgets(line, sizeof(line), f) != NULL) {
        double values[COLUMNS];
        char *p = line, *end;
        int c;
        if (line[0] == '\n' || line[0] == '\0') continue;
        for (c = 0; c < COLUMNS; c++) {
            values[c] = strtod(p, &end);
            if (end == p || (*end != ',' && *end != '\n' && *end != '\r' && *end != '\0')) {
                fprintf(stderr, "lockstep: %s: row %ld: expected %d numbers\n", path, n + 1, COLUMNS);
                fclose(f);
                return -1;
            }
            p = *end == ',' ? end + 1 : end;
        }
        if (n == cap) {
            row_t *more = realloc(*rows, (size_t)(cap *= 2) * sizeof(row_t));
            if (more == NULL) {
                fprintf(stderr, "lockstep: out of memory\n");
                fclose(f);
                return -1;
            }
            *rows = more;
        }
        (*rows)[n].k = values[0];
        memcpy((*rows)[n].q, values + 2, sizeof((*rows)[n].q));
        for (c = 0; c < WINDOWS; c++) memcpy((*rows)[n].w[c], values + 2 + SSC_NQ + c * WSIZE, sizeof(double) * WSIZE);
        n++;
    }
    fclose(f);
    return n;
}

static int run(ssc_controller *c, const row_t *r, double u[SSC_NU]) {
#if SSC_KIND_GPC
    return ssc_step(c, r->q, r->w[0], NULL, NULL, u);
#else
    return ssc_step(c, r->q, r->w[0], r->w[1], r->w[2], u);
#endif
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
    static ssc_controller controller; /* static storage: no allocation in the step */
    row_t *rows = NULL;
    long n, k, repeats = 0;
    double u[SSC_NU], best = 0.0, sink = 0.0;
    int i;
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s INPUTS.csv [REPEATS]\n", argv[0]);
        return 2;
    }
    if (argc == 3 && (repeats = strtol(argv[2], NULL, 10)) < 1) {
        fprintf(stderr, "lockstep: REPEATS must be a whole number >= 1, got %s\n", argv[2]);
        return 2;
    }
    if ((n = read_rows(argv[1], &rows)) < 0) return 2;
    ssc_init(&controller);
    printf("k");
    for (i = 0; i < SSC_NU; i++) printf(",u%d", i + 1);
    printf("\n");
    for (k = 0; k < n; k++) {
        const int rc = run(&controller, &rows[k], u);
        if (rc != SSC_OK) {
            fprintf(stderr, "lockstep: step %.0f: %s\n", rows[k].k, ssc_error_text(rc));
            free(rows);
            return 1;
        }
        printf("%.0f", rows[k].k);
        for (i = 0; i < SSC_NU; i++) printf(",%.17g", u[i]);
        printf("\n");
    }
    for (long pass = 0; pass < repeats; pass++) {
        const double t0 = now();
        ssc_reset(&controller);
        for (k = 0; k < n; k++) {
            run(&controller, &rows[k], u);
            sink += u[0];
        }
        {
            const double t = (now() - t0) / (double)n;
            if (pass == 0 || t < best) best = t;
        }
    }
    if (repeats > 0)
        fprintf(stderr, "lockstep: %ld steps x %ld passes: %.3f us per step (fastest pass)%s\n", n, repeats,
                best * 1e6, sink == sink ? "" : " ");
    free(rows);
    return 0;
}
