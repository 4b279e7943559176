/*
 * The Sliding Star GPC's prediction and criterion pieces in plain C (two outputs y = (x, z)):
 * the closed-form series of alpha = A2 Ts (controllers.predictor), the ZOH model (10) and its
 * incremental extension (14), the prediction (11)-(12), the rank test of the stacked system (19)
 * and the stacked system itself. Header only, no Python API, no allocation, libm only: shared by
 * the controllers' compiled GPC step (_kernels_prediction.h, _kernels_criterion.h) and the
 * exported C of sliding-star export-c, which copies this file (ssc_gpc_prediction.h).
 *
 * Matrices are row-major and flat: a2 (2, 2), bg (2, 3) with row stride 3 (nu columns used),
 * a (4, 4), b (4, 3) with row stride 3, the packed ap (nx, nx), bp (nx, nu), nx = 4 or 6.
 */
#ifndef SLIDING_STAR_GPC_PREDICTION_H
#define SLIDING_STAR_GPC_PREDICTION_H

#include <math.h>
#include <stddef.h>
#include <string.h>

/* The constants of one GPC's prediction and criterion. */
typedef struct {
    double ts;            /* sampling period Ts [s] */
    int n, n_o, n_u;      /* prediction horizon N, first output block N_o, control horizon N_u */
    int nu;               /* designed inputs per step: 2 (the resultant F) or 3 (drive forces) */
    int incremental;      /* 1: the increments (13)-(16), state (14); 0: full actions (10) */
    int held;             /* 1: the moves are held beyond N_u < N (the last column of G M sums H) */
    int series_order;     /* largest order of the series (controllers.predictor.SERIES_ORDER) */
    double series_radius; /* largest N |alpha| of the series (controllers.predictor.SERIES_RADIUS) */
    const double *coef;   /* (3N, series_order + 3): SecondOrderPredictor.coefficients */
    int rows_g, cols, m;  /* rows of Qy G M, columns N_u nu, rows of the stacked system (19) */
    const double *qy;     /* (rows_g,) output weights [1/m] */
    const double *qu;     /* (cols,) input weights [1/N] */
    int qy_is_common;     /* 1: every entry of qy is qy_common */
    double qy_common;     /* the common output weight (qy_is_common) */
    double qu_min, qu_sq; /* min(qu), sum of qu^2 */
    double tol;           /* rank tolerance of the stacked system (max(m, cols) machine epsilon) */
} gpc_problem;

/* alpha = A2 Ts (row-major), its trace and determinant, and the series order; 0, or -1 if
 * N |alpha| > series_radius. */
static inline int gpc_series(const gpc_problem *g, const double a2[4], double al[4], double *tr, double *det,
                             int *order) {
    const double ts = g->ts;
    al[0] = a2[0] * ts, al[1] = a2[1] * ts, al[2] = a2[2] * ts, al[3] = a2[3] * ts;
    const double radius = fmax(fabs(al[0]) + fabs(al[2]), fabs(al[1]) + fabs(al[3]));
    if (!(radius * g->n <= g->series_radius)) return -1;
    *tr = al[0] + al[3];
    *det = al[0] * al[3] - al[1] * al[2];
    /* Series order: smallest K with (N |alpha|)^(K+1) / (K+1)! < 1e-17 (the terms left out). */
    const double x = radius * g->n;
    int k = 0;
    double term = x;
    while (k < g->series_order && term > 1e-17) {
        k += 1;
        term *= x / (k + 1);
    }
    *order = k;
    return 0;
}

/* The closed-form prediction (11)-(12), (14) of controllers.predictor: the free response (N, 2)
 * into free_resp, the Markov parameters H_j and their running sums into h and h_sum (h_sum only
 * if N_u < N), stored by input column: h[c 2N + 2(j-1) + r] = H_j[r][c] (the columns of G,
 * eq. (12)). d: the velocity (full actions) or the acceleration d2 (increments) of the state, y the
 * position, d1 the velocity (increments only); prod: (series_order + 3, 2 + 2 nu) doubles of
 * scratch. 0, or -1 beyond the series radius. */
static inline int gpc_markov(const gpc_problem *g, const double a2[4], const double *bg, const double d[2],
                             const double y[2], const double d1[2], double *prod, double *free_resp, double *h,
                             double *h_sum) {
    const double ts = g->ts;
    const int n = g->n, nu = g->nu, width = 2 + 2 * nu;
    double al[4], tr, det;
    int order;
    if (gpc_series(g, a2, al, &tr, &det, &order) != 0) return -1;
    const double a11 = al[0], a12 = al[1], a21 = al[2], a22 = al[3];
    /* Basis rows: [j-term; constant; alpha (scaled d, Ts^2 Bg); (scaled d, Ts^2 Bg)]. */
    const double t2 = ts * ts;
    const double ds0 = g->incremental ? t2 * d[0] : ts * d[0], ds1 = g->incremental ? t2 * d[1] : ts * d[1];
    double basis[4][8];
    memset(basis, 0, sizeof(basis));
    if (g->incremental) basis[0][0] = ts * d1[0], basis[0][1] = ts * d1[1];
    basis[1][0] = y[0], basis[1][1] = y[1];
    basis[2][0] = a11 * ds0 + a12 * ds1, basis[2][1] = a21 * ds0 + a22 * ds1;
    basis[3][0] = ds0, basis[3][1] = ds1;
    for (int c = 0; c < nu; c++) {
        const double r0 = t2 * bg[c], r1 = t2 * bg[3 + c];
        basis[2][2 + c] = a11 * r0 + a12 * r1;
        basis[2][2 + nu + c] = a21 * r0 + a22 * r1;
        basis[3][2 + c] = r0;
        basis[3][2 + nu + c] = r1;
    }
    /* Cayley-Hamilton: alpha^m = p_m alpha + q_m I; rows of the coefficients times the basis. */
    for (int c = 0; c < width; c++) {
        prod[0 * width + c] = basis[0][c];
        prod[1 * width + c] = basis[1][c];
        prod[2 * width + c] = basis[3][c];
    }
    double p = 0.0, q = 1.0;
    for (int k = 1; k <= order; k++) {
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn;
        for (int c = 0; c < width; c++) prod[(2 + k) * width + c] = p * basis[2][c] + q * basis[3][c];
    }
    /* All N blocks: every block is a alpha + b I, eqs. (11)-(12), (14). */
    const int kk = order + 3, stride = g->series_order + 3;
    const double *coef = g->coef;
    for (int i = 0; i < n; i++) { /* free response rows: columns 0, 1 */
        double s0 = 0.0, s1 = 0.0;
        const double *row = coef + (size_t)i * stride;
        for (int r = 0; r < kk; r++) {
            s0 += row[r] * prod[r * width];
            s1 += row[r] * prod[r * width + 1];
        }
        free_resp[2 * i] = s0, free_resp[2 * i + 1] = s1;
    }
    const int blocks = g->n_u < n ? 2 : 1;
    for (int part = 0; part < blocks; part++) {
        double *out = part == 0 ? h : h_sum;
        for (int i = 0; i < n; i++) {
            const double *row = coef + (size_t)((1 + part) * n + i) * stride;
            double acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; /* H_(i+1) row-major (2, nu) */
            for (int r = 0; r < kk; r++) {
                const double a = row[r], *pr = prod + r * width + 2;
                for (int c = 0; c < 2 * nu; c++) acc[c] += a * pr[c];
            }
            for (int c = 0; c < nu; c++) {
                out[(size_t)c * 2 * n + 2 * i] = acc[c];
                out[(size_t)c * 2 * n + 2 * i + 1] = acc[nu + c];
            }
        }
    }
    return 0;
}

/* The ZOH model (10) in closed form from the same series: A (4, 4) and B (4, nu) (row stride 3),
 * A = [[I, Ts phi1], [0, exp(alpha)]], B = [[Ts^2 phi2 Bg], [Ts phi1 Bg]]; 0, or -1 beyond the
 * radius (where gpc_markov declines too). */
static inline int gpc_discrete_model(const gpc_problem *g, const double a2[4], const double *bg, double *a,
                                     double *b) {
    const double ts = g->ts;
    const int nu = g->nu;
    double al4[4], tr, det;
    int order;
    if (gpc_series(g, a2, al4, &tr, &det, &order) != 0) return -1;
    /* exp(alpha), phi1, phi2 = sum c_m alpha^m, alpha^m = p_m alpha + q_m I. */
    double sa[3] = {0.0, 0.0, 0.0}, si[3] = {0.0, 0.0, 0.0};
    double p = 0.0, q = 1.0, fact = 1.0;
    for (int m = 0; m <= order; m++) {
        const double c[3] = {1.0 / fact, 1.0 / (fact * (m + 1)), 1.0 / (fact * (m + 1) * (m + 2))};
        for (int r = 0; r < 3; r++) {
            sa[r] += c[r] * p;
            si[r] += c[r] * q;
        }
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn, fact = fact * (m + 1);
    }
    double e[2][2], phi1[2][2], phi2[2][2];
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            const double id = i == j ? 1.0 : 0.0, al = al4[2 * i + j];
            e[i][j] = sa[0] * al + si[0] * id;
            phi1[i][j] = sa[1] * al + si[1] * id;
            phi2[i][j] = sa[2] * al + si[2] * id;
        }
    memset(a, 0, 16 * sizeof(double));
    for (int i = 0; i < 2; i++) {
        a[i * 4 + i] = 1.0;
        for (int j = 0; j < 2; j++) {
            a[i * 4 + 2 + j] = ts * phi1[i][j];
            a[(2 + i) * 4 + 2 + j] = e[i][j];
        }
        for (int c = 0; c < nu; c++) {
            b[i * 3 + c] = ts * ts * (phi2[i][0] * bg[c] + phi2[i][1] * bg[3 + c]);
            b[(2 + i) * 3 + c] = ts * (phi1[i][0] * bg[c] + phi1[i][1] * bg[3 + c]);
        }
    }
    return 0;
}

/* The state model of the criterion, packed row-major: A (nx, nx), B (nx, nu) of (10) (nx = 4), or of
 * the incremental model (14) built from them (nx = 6): [[I, C A Ts], [0, A]], [[C B], [B / Ts]]. */
static inline void gpc_state_model(const gpc_problem *g, const double *a, const double *b, double *ap, double *bp) {
    const int nu = g->nu, nx = g->incremental ? 6 : 4;
    memset(ap, 0, (size_t)nx * nx * sizeof(double));
    if (g->incremental) { /* eq. (14) */
        ap[0 * nx + 0] = ap[1 * nx + 1] = 1.0;
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 4; j++) ap[i * nx + 2 + j] = a[i * 4 + j] * g->ts;
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++) ap[(2 + i) * nx + 2 + j] = a[i * 4 + j];
        for (int c = 0; c < nu; c++) {
            bp[0 * nu + c] = b[c], bp[1 * nu + c] = b[3 + c];
            for (int i = 0; i < 4; i++) bp[(2 + i) * nu + c] = b[i * 3 + c] / g->ts;
        }
    } else {
        for (int i = 0; i < 4; i++) {
            for (int j = 0; j < 4; j++) ap[i * nx + j] = a[i * 4 + j];
            for (int c = 0; c < nu; c++) bp[i * nu + c] = b[i * 3 + c];
        }
    }
}

/* Whether the stacked system (19) certainly has full numerical rank, so that the least-squares
 * minimiser is the one the Riccati recursion computes (the reference, controllers.gpc._solve_full_rank,
 * falls back to minimum norm where min |R_ii| <= tol max |R_ii|). The Qu rows give
 * sigma_min >= min(qu) and max |R_ii| <= ||S||_F; ||S||_F^2 <= N (max qy)^2 sum_j (||H_j||^2 +
 * ||H_1 + ... + H_j||^2) + ||qu||^2 (every column of G M is a shifted copy of one of H's or of the
 * running sums' columns), with H_j = C A^(j-1) B of the packed model (ap, bp), eq. (12). */
static inline int gpc_rank_certain(const gpc_problem *g, const double *ap, const double *bp) {
    const int nx = g->incremental ? 6 : 4, nu = g->nu, n = g->n;
    double p[6][3], pn[6][3], hs[2][3] = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}}, zz = 0.0, qmax = 0.0;
    for (int i = 0; i < nx; i++)
        for (int c = 0; c < nu; c++) p[i][c] = bp[i * nu + c];
    for (int j = 1; j <= n; j++) { /* P = A^(j-1) B; H_j = C P = its rows 0, 1 */
        for (int r = 0; r < 2; r++)
            for (int c = 0; c < nu; c++) {
                hs[r][c] += p[r][c];
                zz += p[r][c] * p[r][c] + hs[r][c] * hs[r][c];
            }
        for (int i = 0; i < nx; i++)
            for (int c = 0; c < nu; c++) {
                double s = 0.0;
                for (int k = 0; k < nx; k++) s += ap[i * nx + k] * p[k][c];
                pn[i][c] = s;
            }
        memcpy(p, pn, sizeof(p));
    }
    for (int r = 0; r < g->rows_g; r++) qmax = fmax(qmax, g->qy[r]);
    return g->qu_min > g->tol * sqrt(n * qmax * qmax * zz + g->qu_sq);
}

/* The stacked system (19) [Qy G M | Qy (w - f); Qu | 0] into aug (column-major, m x (cols + 1)),
 * from z: H and H_sum by input column, as gpc_markov writes them (scaled here in place by a common
 * qy). G is block lower-triangular Toeplitz in the Markov parameters, block (i, l) = H_(i-l+1)
 * (row i of the outputs k+i+1, column l of the moves), and the last column, if the moves are held
 * beyond N_u, holds the running sums (eq. (17)), as gpc._stacked_system builds it. Column (l, c) is
 * input c's column of H shifted down by l blocks: zeros, then one copy. */
static inline void gpc_stacked_system(const gpc_problem *g, double *z, const double *free_resp, const double *w,
                                      double *aug) {
    const int rg = g->rows_g, cols = g->cols, m = g->m, r0 = g->n_o * 2;
    const int n = g->n, nu = g->nu, n_u = g->n_u, n_o = g->n_o;
    const size_t zsize = (size_t)2 * n * 2 * nu;
    const double cq = g->qy_common;
    const int common = g->qy_is_common;
    if (common && cq != 1.0)
        for (size_t i = 0; i < zsize; i++) z[i] *= cq; /* Qy G, eq. (19), one weight for every row */
    for (int col = 0; col < cols; col++) {
        const int l = col / nu, ci = col % nu;
        const double *src = z + ((l == n_u - 1 && g->held) ? (size_t)n * 2 * nu : 0) + (size_t)ci * 2 * n;
        double *dst = aug + (size_t)col * m;
        const int first = l > n_o ? l : n_o; /* first block row i >= n_o with i >= l */
        memset(dst, 0, (size_t)2 * (first - n_o) * sizeof(double));
        memcpy(dst + 2 * (first - n_o), src + 2 * (first - l), (size_t)2 * (n - first) * sizeof(double));
        if (!common)
            for (int r = 0; r < rg; r++) dst[r] *= g->qy[r];
        for (int r = 0; r < cols; r++) dst[rg + r] = 0.0; /* [Qu | 0] below, eq. (19) */
        dst[rg + col] = g->qu[col];
    }
    double *rhs = aug + (size_t)cols * m; /* Qy (w - f), eq. (19) */
    for (int r = 0; r < rg; r++)
        rhs[r] = common ? cq * (w[r0 + r] - free_resp[r0 + r]) : g->qy[r] * (w[r0 + r] - free_resp[r0 + r]);
    for (int r = 0; r < cols; r++) rhs[rg + r] = 0.0;
}

#endif /* SLIDING_STAR_GPC_PREDICTION_H */
