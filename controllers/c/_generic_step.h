/* The pieces of the generic GPC step on k outputs and nu inputs, transcribing
 * controllers/generic_step.py (GenericStep.velocity_matrix, GenericStep.discrete_model,
 * solve_normal) in plain C on row-major arrays: the probes and the difference linearization
 * (7)-(8), the ZOH model (10) or its incremental extension (14) from the power series of
 * alpha = A2 Ts, and the normal equations of the distribution (6). No Python API; LAPACK's
 * dgesv is the caller's (SciPy's, as generic_step.solve_normal calls it).
 * Part of sliding_star.controllers._generic_kernels: included once by _generic_kernels.c. */
#ifndef SLIDING_STAR_GENERIC_STEP_H
#define SLIDING_STAR_GENERIC_STEP_H

#include <math.h>
#include <string.h>

#define GS_SERIES_RADIUS 0.5 /* generic_step.SERIES_RADIUS */
#define GS_MAX_ORDER 16      /* generic_step._SERIES_MAX_ORDER */
#define GS_BLOCKS 6          /* blocks of the coefficient table: 6 for (14), 4 for (10) */

/* The velocities (m, k) at which (7)-(8) evaluate f into rows, and per column i of A2 the rows
 * hi[i], lo[i] (-1: the zero velocity, f = 0) and the denominator den[i] of its difference
 * (f(hi) - f(lo)) / den (GenericStep.velocity_matrix; the zero components replaced by eps,
 * section 2.2). Returns m (<= 2k + 1). */
static int gs_probes(int k, const double *yd, double eps, double *rows, int *hi, int *lo, double *den) {
    double v[EST_MAX_N];
    memcpy(v, yd, (size_t)k * sizeof(double));
    memcpy(rows, v, (size_t)k * sizeof(double));
    int m = 1, prev = 0; /* the row of the previous lo (row 0: y' itself) */
    for (int i = 0; i < k; i++) {
        if (fabs(v[i]) < eps) {
            memcpy(rows + (size_t)m * k, v, (size_t)k * sizeof(double));
            rows[(size_t)m * k + i] = eps;
            hi[i] = m++;
            den[i] = eps;
        } else {
            hi[i] = prev;
            den[i] = v[i];
        }
        v[i] = 0.0;
        int moving = 0;
        for (int j = 0; j < k; j++) moving |= v[j] != 0.0;
        if (moving) {
            memcpy(rows + (size_t)m * k, v, (size_t)k * sizeof(double));
            prev = m++;
        } else {
            prev = -1;
        }
        lo[i] = prev;
    }
    return m;
}

/* A2 (k, k) of (7)-(8) from f (m, k) at the probes' rows: column i = (f(hi_i) - f(lo_i)) / den_i. */
static void gs_velocity_matrix(int k, const double *f, const int *hi, const int *lo, const double *den, double *a2) {
    for (int i = 0; i < k; i++)
        for (int r = 0; r < k; r++) {
            const double f_lo = lo[i] >= 0 ? f[(size_t)lo[i] * k + r] : 0.0;
            a2[r * k + i] = (f[(size_t)hi[i] * k + r] - f_lo) / den[i]; /* eq. (8) */
        }
}

/* The order of phi2's Horner series at |alpha|_1 = norm (generic_step._series_order). */
static int gs_series_order(double norm) {
    int order = 0;
    double term = norm * (1.0 / 6.0); /* norm^(order+1) / (order+3)!: the first term left out */
    while (order < GS_MAX_ORDER && term > 0.5e-18) {
        order += 1;
        term *= norm / (order + 3);
    }
    return order;
}

/* The coefficient table (GenericStep._table: its columns do not depend on the order it is cut at)
 * into table[b * (GS_MAX_ORDER + 1) + m], m = 0 ... GS_MAX_ORDER:
 * incremental (14) B~ = [Ts^2 phi2; Ts phi2; phi1] Bg and A~'s changing column [Ts^2 phi1; Ts phi1;
 * exp(alpha)]; full actions (10) B = [Ts^2 phi2; Ts phi1] Bg and A's [Ts phi1; exp(alpha)]. */
static void gs_table(int incremental, double ts, double *table) {
    double fact[GS_MAX_ORDER + 3];
    fact[0] = 1.0;
    for (int i = 1; i < GS_MAX_ORDER + 3; i++) fact[i] = fact[i - 1] * i; /* exact up to 18! */
    const int stride = GS_MAX_ORDER + 1;
    for (int m = 0; m <= GS_MAX_ORDER; m++) {
        const double phi2 = 1.0 / fact[m + 2], phi1 = 1.0 / fact[m + 1], expo = 1.0 / fact[m];
        const double tt = ts * ts;
        if (incremental) {
            const double rows[6] = {tt * phi2, ts * phi2, phi1, tt * phi1, ts * phi1, expo};
            for (int b = 0; b < 6; b++) table[b * stride + m] = rows[b];
        } else {
            const double rows[4] = {tt * phi2, ts * phi1, ts * phi1, expo};
            for (int b = 0; b < 4; b++) table[b * stride + m] = rows[b];
        }
    }
}

/* |alpha|_1 (the largest column sum of |alpha|, alpha (k, k) row-major), in the order of
 * GenericStep.discrete_model. */
static double gs_norm1(int k, const double *alpha) {
    double best = 0.0;
    for (int c = 0; c < k; c++) {
        double s = 0.0;
        for (int r = 0; r < k; r++) s += fabs(alpha[r * k + c]);
        if (c == 0 || s > best) best = s;
    }
    return best;
}

/* A (nx, nx) and B (nx, nu) of (10) (nx = 2k) or (14) (nx = 3k) from A2 (k, k) and Bg (k, nu)
 * within the series radius (GenericStep.discrete_model): every block from one product of the
 * coefficient table (gs_table) cut at the series' order with the powers I, alpha, ..., alpha^order
 * (powers: (GS_MAX_ORDER + 1) k k doubles of scratch).
 * A's constant blocks are written here too. 0, or -1 beyond the radius (the caller declines:
 * the exponential route of zoh_second_order is the Python step's). */
static int gs_discrete_model(int k, int nu, int incremental, double ts, const double *table, const double *a2,
                             const double *bg, double *powers, double *a, double *b) {
    const int kk = k * k, nx = incremental ? 3 * k : 2 * k, nb = incremental ? 6 : 4, stride = GS_MAX_ORDER + 1;
    double *alpha = powers + kk;
    for (int i = 0; i < kk; i++) alpha[i] = a2[i] * ts;
    const double norm = gs_norm1(k, alpha);
    if (!(norm <= GS_SERIES_RADIUS)) return -1;
    const int order = gs_series_order(norm);
    for (int i = 0; i < kk; i++) powers[i] = i % (k + 1) == 0 ? 1.0 : 0.0;
    for (int m = 2; m <= order; m++) { /* alpha^m = alpha^(m-1) alpha */
        const double *prev = powers + (size_t)(m - 1) * kk;
        double *out = powers + (size_t)m * kk;
        for (int r = 0; r < k; r++)
            for (int c = 0; c < k; c++) {
                double s = 0.0;
                for (int j = 0; j < k; j++) s += prev[r * k + j] * alpha[j * k + c];
                out[r * k + c] = s;
            }
    }
    double blocks[GS_BLOCKS * EST_MAX_N * EST_MAX_N]; /* (nb, k, k): the blocks of B's rows, then A's */
    for (int bl = 0; bl < nb; bl++)
        for (int e = 0; e < kk; e++) {
            double s = 0.0;
            for (int m = 0; m <= order; m++) s += table[bl * stride + m] * powers[(size_t)m * kk + e];
            blocks[bl * kk + e] = s;
        }
    const int nbb = incremental ? 3 : 2; /* the input blocks */
    memset(a, 0, (size_t)nx * nx * sizeof(double));
    for (int i = 0; i < 2 * k; i++) a[i * nx + i] = 1.0; /* [[I, Ts I], [0, I]] of (14), or the I of (10) */
    if (incremental)
        for (int i = 0; i < k; i++) a[i * nx + k + i] = ts;
    for (int bl = 0; bl < nb - nbb; bl++) /* A's changing (last) block column */
        for (int r = 0; r < k; r++)
            for (int c = 0; c < k; c++) a[(bl * k + r) * nx + (nx - k) + c] = blocks[(nbb + bl) * kk + r * k + c];
    for (int bl = 0; bl < nbb; bl++) /* B = blocks Bg */
        for (int r = 0; r < k; r++)
            for (int c = 0; c < nu; c++) {
                double s = 0.0;
                for (int j = 0; j < k; j++) s += blocks[bl * kk + r * k + j] * bg[j * nu + c];
                b[(bl * k + r) * nu + c] = s;
            }
    return 0;
}

#endif
