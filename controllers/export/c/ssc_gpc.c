/*
 * One step of the GPC (full control actions (10)-(12), (17)-(19), or increments (13)-(16)) for
 * Sliding Star, with every parameter baked into ssc_params.h / ssc_params.c:
 *
 *   the platform position y(k) from the encoders (forward kinematics of the nominal geometry);
 *   the velocity estimate ("disturbance": the backward difference advanced by half a sample with
 *   the model's acceleration under the forces applied over the last period, corrected by what
 *   the encoders' second difference says it missed; or "difference", the backward difference);
 *   the difference linearization (7)-(9) at X(k); the exact ZOH model (10) (or (14)) by the
 *   closed-form series of the prediction; criterion (17)-(19) by the square-root Riccati
 *   recursion; with bounds, if its moves leave the box, the stacked system (19) from the
 *   prediction (11)-(12) and the dual active-set QP on its QR; the distribution (6).
 *
 * The model, the velocity part of the linearization, the recursion and the QP are the compiled
 * kernels' own C, copied (ssc_closed_form.h, ssc_linearization.h, ssc_riccati.h, ssc_qp.h, with the
 * plain Householder QR of ssc_householder.h in place of LAPACK).
 * No allocation: every array is in ssc_controller (sizes from ssc_params.h).
 */
#include <math.h>
#include <string.h>

#include "ssc.h"
#include "ssc_closed_form.h"
#include "ssc_linearization.h"
#include "ssc_riccati.h"
#if SSC_BOUNDED
#include "ssc_qp.h"
#endif

#define NX (SSC_INCREMENTAL ? 6 : 4)
#define NV SSC_NDESIGN

void ssc_reset(ssc_controller *c) { memset(c, 0, sizeof(*c)); }

int ssc_init(ssc_controller *c) {
    ssc_reset(c);
    return SSC_OK;
}

/* ------------------------------------------------------------------ linearized model */
/* The model at y(k) and its linearization: A2 of (7)-(9) and the input block Bg (2, NV) of B_c. */
static void linearized_model(const Terms *t, double v0, double v1, double a2[4], double bg[2][3]) {
    double f_x[2];
    int i;
    terms_f(t, v0, v1, f_x);                        /* eq. (5) */
    velocity_matrix_2(t, v0, v1, f_x, SSC_EPS, a2); /* eqs. (7)-(9) */
    if (NV == 2) { /* B_c = [0; g(y)], eq. (5) */
        bg[0][0] = t->g11, bg[0][1] = t->g12, bg[1][0] = t->g12, bg[1][1] = t->g22;
        bg[0][2] = bg[1][2] = 0.0;
    } else { /* B_c = [0; g J^T]: drive forces beyond gravity compensation, eq. (4) */
        for (i = 0; i < 3; i++) {
            bg[0][i] = t->g11 * t->jq[i][0] + t->g12 * t->jq[i][1];
            bg[1][i] = t->g12 * t->jq[i][0] + t->g22 * t->jq[i][1];
        }
    }
}

/* alpha = A2 Ts (row-major), its trace and determinant, and the series order; 0, or -1 if
 * N |alpha| > SSC_SERIES_RADIUS. */
static int series(const double a2[4], double al[4], double *tr, double *det, int *order) {
    const double ts = SSC_TS;
    double radius, x, term;
    int k = 0;
    al[0] = a2[0] * ts, al[1] = a2[1] * ts, al[2] = a2[2] * ts, al[3] = a2[3] * ts;
    radius = fmax(fabs(al[0]) + fabs(al[2]), fabs(al[1]) + fabs(al[3]));
    if (!(radius * SSC_N <= SSC_SERIES_RADIUS)) return -1;
    *tr = al[0] + al[3];
    *det = al[0] * al[3] - al[1] * al[2];
    /* Series order: smallest K with (N |alpha|)^(K+1) / (K+1)! < 1e-17 (the terms left out). */
    x = radius * SSC_N;
    term = x;
    while (k < SSC_SERIES_ORDER && term > 1e-17) {
        k += 1;
        term *= x / (k + 1);
    }
    *order = k;
    return 0;
}

/* The ZOH model (10) in closed form: A = [[I, Ts phi1], [0, exp(alpha)]],
 * B = [[Ts^2 phi2 Bg], [Ts phi1 Bg]]; 0, or -1 beyond the series radius. */
static int discrete_model(const double a2[4], double bg[2][3], double a[4][4], double b[4][3]) {
    const double ts = SSC_TS;
    double al4[4], tr, det, sa[3] = {0.0, 0.0, 0.0}, si[3] = {0.0, 0.0, 0.0}, p = 0.0, q = 1.0, fact = 1.0;
    double e[2][2], phi1[2][2], phi2[2][2];
    int order, m, r, i, j, col;
    if (series(a2, al4, &tr, &det, &order) != 0) return -1;
    /* exp(alpha), phi1, phi2 = sum c_m alpha^m, alpha^m = p_m alpha + q_m I. */
    for (m = 0; m <= order; m++) {
        const double cm[3] = {1.0 / fact, 1.0 / (fact * (m + 1)), 1.0 / (fact * (m + 1) * (m + 2))};
        const double pn = tr * p + q, qn = -det * p;
        for (r = 0; r < 3; r++) {
            sa[r] += cm[r] * p;
            si[r] += cm[r] * q;
        }
        p = pn, q = qn, fact = fact * (m + 1);
    }
    for (i = 0; i < 2; i++)
        for (j = 0; j < 2; j++) {
            const double id = i == j ? 1.0 : 0.0, al = al4[2 * i + j];
            e[i][j] = sa[0] * al + si[0] * id;
            phi1[i][j] = sa[1] * al + si[1] * id;
            phi2[i][j] = sa[2] * al + si[2] * id;
        }
    memset(a, 0, 16 * sizeof(double));
    for (i = 0; i < 2; i++) {
        a[i][i] = 1.0;
        for (j = 0; j < 2; j++) {
            a[i][2 + j] = ts * phi1[i][j];
            a[2 + i][2 + j] = e[i][j];
        }
        for (col = 0; col < NV; col++) {
            b[i][col] = ts * ts * (phi2[i][0] * bg[0][col] + phi2[i][1] * bg[1][col]);
            b[2 + i][col] = ts * (phi1[i][0] * bg[0][col] + phi1[i][1] * bg[1][col]);
        }
    }
    return 0;
}

/* The state model of the criterion, packed row-major: A (NX, NX), B (NX, NV) of (10), or of the
 * incremental model (14): [[I, C A Ts], [0, A]], [[C B], [B / Ts]]. */
static void state_model(double a[4][4], double b[4][3], double *ap, double *bp) {
    int i, j, col;
    memset(ap, 0, (size_t)NX * NX * sizeof(double));
    if (SSC_INCREMENTAL) {
        ap[0 * NX + 0] = ap[1 * NX + 1] = 1.0;
        for (i = 0; i < 2; i++)
            for (j = 0; j < 4; j++) ap[i * NX + 2 + j] = a[i][j] * SSC_TS;
        for (i = 0; i < 4; i++)
            for (j = 0; j < 4; j++) ap[(2 + i) * NX + 2 + j] = a[i][j];
        for (col = 0; col < NV; col++) {
            bp[0 * NV + col] = b[0][col], bp[1 * NV + col] = b[1][col];
            for (i = 0; i < 4; i++) bp[(2 + i) * NV + col] = b[i][col] / SSC_TS;
        }
    } else {
        for (i = 0; i < 4; i++) {
            for (j = 0; j < 4; j++) ap[i * NX + j] = a[i][j];
            for (col = 0; col < NV; col++) bp[i * NV + col] = b[i][col];
        }
    }
}

/* ------------------------------------------------------------------------- criterion */
/* Whether the stacked system (19) certainly has full numerical rank (then the least-squares
 * minimiser is the one the Riccati recursion computes): sigma_min >= min(qu) against a bound of
 * ||S||_F from the Markov parameters H_j = C A^(j-1) B, eq. (12). */
static int rank_certain(const double *ap, const double *bp) {
    double p[6][3], pn[6][3], hs[2][3] = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}}, zz = 0.0, qmax = 0.0;
    int i, j, r, col, k;
    for (i = 0; i < NX; i++)
        for (col = 0; col < NV; col++) p[i][col] = bp[i * NV + col];
    for (j = 1; j <= SSC_N; j++) { /* P = A^(j-1) B; H_j = C P = its rows 0, 1 */
        for (r = 0; r < 2; r++)
            for (col = 0; col < NV; col++) {
                hs[r][col] += p[r][col];
                zz += p[r][col] * p[r][col] + hs[r][col] * hs[r][col];
            }
        for (i = 0; i < NX; i++)
            for (col = 0; col < NV; col++) {
                double s = 0.0;
                for (k = 0; k < NX; k++) s += ap[i * NX + k] * p[k][col];
                pn[i][col] = s;
            }
        memcpy(p, pn, sizeof(p));
    }
    for (r = 0; r < SSC_ROWS_G; r++) qmax = fmax(qmax, ssc_qy[r]);
    return ssc_qu_min > ssc_tol * sqrt(SSC_N * qmax * qmax * zz + ssc_qu_sq);
}

/* The first `count` moves of criterion (17)-(18) into v by the Riccati recursion: 0, or an error. */
static int criterion_riccati(ssc_controller *c, const double *ap, const double *bp, const double *x, int count,
                             double *v) {
    static const double c6[12] = {1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0}, c4[8] = {1, 0, 0, 0, 0, 1, 0, 0};
    const ric_dims d = {NX, NV, 2, SSC_N, SSC_NO, SSC_NUC, SSC_TAIL};
    if (!rank_certain(ap, bp)) return SSC_ERR_RANK;
    if (ric_solve(&d, ap, bp, SSC_INCREMENTAL ? c6 : c4, x, c->w, ssc_ric_qy, ssc_qu, count, v, c->ric_work,
                  NULL) != RIC_OK) /* geqrf NULL: householder_qr */
        return SSC_ERR_NONFINITE;
    return SSC_OK;
}

#if SSC_BOUNDED
/* The closed-form prediction (11)-(12): free response (N, 2) into free, the Markov parameters
 * H_j and their running sums into h and h_sum, stored by input column:
 * h[c 2N + 2(j-1) + r] = H_j[r][c] (the columns of G, eq. (12)). 0, or -1 beyond the radius. */
static int markov(ssc_controller *c, const double a2[4], double bg[2][3], const double d[2],
                  const double y[2], double *free_resp, double *h, double *h_sum) {
    const double ts = SSC_TS, t2 = ts * ts;
    const int n = SSC_N, width = 2 + 2 * NV, kk_stride = SSC_SERIES_ORDER + 3;
    double al[4], tr, det, basis[4][8], p = 0.0, q = 1.0, *prod = c->scratch;
    int order, col, k, i, r, part, kk;
    const double ds0 = ts * d[0], ds1 = ts * d[1];
    if (series(a2, al, &tr, &det, &order) != 0) return -1;
    /* Basis rows: [j-term; constant; alpha (scaled d, Ts^2 Bg); (scaled d, Ts^2 Bg)]. */
    memset(basis, 0, sizeof(basis));
    basis[1][0] = y[0], basis[1][1] = y[1];
    basis[2][0] = al[0] * ds0 + al[1] * ds1, basis[2][1] = al[2] * ds0 + al[3] * ds1;
    basis[3][0] = ds0, basis[3][1] = ds1;
    for (col = 0; col < NV; col++) {
        const double r0 = t2 * bg[0][col], r1 = t2 * bg[1][col];
        basis[2][2 + col] = al[0] * r0 + al[1] * r1;
        basis[2][2 + NV + col] = al[2] * r0 + al[3] * r1;
        basis[3][2 + col] = r0;
        basis[3][2 + NV + col] = r1;
    }
    /* Cayley-Hamilton: alpha^m = p_m alpha + q_m I; rows of the coefficients times the basis. */
    for (col = 0; col < width; col++) {
        prod[0 * width + col] = basis[0][col];
        prod[1 * width + col] = basis[1][col];
        prod[2 * width + col] = basis[3][col];
    }
    for (k = 1; k <= order; k++) {
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn;
        for (col = 0; col < width; col++) prod[(2 + k) * width + col] = p * basis[2][col] + q * basis[3][col];
    }
    kk = order + 3;
    for (i = 0; i < n; i++) { /* free response rows: columns 0, 1 */
        double s0 = 0.0, s1 = 0.0;
        const double *row = ssc_coef + (size_t)i * kk_stride;
        for (r = 0; r < kk; r++) {
            s0 += row[r] * prod[r * width];
            s1 += row[r] * prod[r * width + 1];
        }
        free_resp[2 * i] = s0, free_resp[2 * i + 1] = s1;
    }
    for (part = 0; part < (SSC_NUC < n ? 2 : 1); part++) {
        double *out = part == 0 ? h : h_sum;
        for (i = 0; i < n; i++) {
            const double *row = ssc_coef + (size_t)((1 + part) * n + i) * kk_stride;
            double acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; /* H_(i+1) row-major (2, NV) */
            for (r = 0; r < kk; r++) {
                const double a = row[r], *pr = prod + r * width + 2;
                for (col = 0; col < 2 * NV; col++) acc[col] += a * pr[col];
            }
            for (col = 0; col < NV; col++) {
                out[(size_t)col * 2 * n + 2 * i] = acc[col];
                out[(size_t)col * 2 * n + 2 * i + 1] = acc[NV + col];
            }
        }
    }
    return 0;
}

/* The stacked system (19) [Qy G M | Qy (w - f); Qu | 0] into c->aug (column-major, M x (COLS+1)). */
static void stacked_system(ssc_controller *c, const double *free_resp, const double *w) {
    const int rg = SSC_ROWS_G, cols = SSC_COLS, m = SSC_M, r0 = SSC_NO * 2, n = SSC_N, n_u = SSC_NUC;
    const int zsize = 2 * SSC_N * 2 * NV, held = SSC_NUC < SSC_N && SSC_TAIL == RIC_TAIL_HOLD;
    double *z = c->z, *aug = c->aug, *rhs;
    const double cq = ssc_qy_common;
    const int common = ssc_qy_is_common;
    int i, col, r;
    if (common && cq != 1.0)
        for (i = 0; i < zsize; i++) z[i] *= cq; /* Qy G, eq. (19), one weight for every row */
    /* Column (l, ci) of Qy G M is input ci's column of H shifted down by l blocks (the running
     * sums in the last column when the moves are held beyond N_u), eqs. (12), (17). */
    for (col = 0; col < cols; col++) {
        const int l = col / NV, ci = col % NV;
        const double *src = z + ((l == n_u - 1 && held) ? n * 2 * NV : 0) + ci * 2 * n;
        double *dst = aug + (size_t)col * m;
        const int first = l > SSC_NO ? l : SSC_NO; /* first block row i >= N_o with i >= l */
        memset(dst, 0, (size_t)2 * (first - SSC_NO) * sizeof(double));
        memcpy(dst + 2 * (first - SSC_NO), src + 2 * (first - l), (size_t)2 * (n - first) * sizeof(double));
        if (!common)
            for (r = 0; r < rg; r++) dst[r] *= ssc_qy[r];
        for (r = 0; r < cols; r++) dst[rg + r] = 0.0; /* [Qu | 0] below, eq. (19) */
        dst[rg + col] = ssc_qu[col];
    }
    rhs = aug + (size_t)cols * m; /* Qy (w - f), eq. (19) */
    for (r = 0; r < rg; r++)
        rhs[r] = common ? cq * (w[r0 + r] - free_resp[r0 + r]) : ssc_qy[r] * (w[r0 + r] - free_resp[r0 + r]);
    for (r = 0; r < cols; r++) rhs[rg + r] = 0.0;
}

/* Whether the moves v lie in the box [lb, ub] (the QP's feasibility test). */
static int inside_box(const ssc_controller *c, const double *v) {
    int i;
    for (i = 0; i < SSC_COLS; i++) {
        if (v[i] < c->lb[i] - QP_FEASIBILITY_TOL * (1.0 + fabs(c->lb[i]))) return 0;
        if (v[i] > c->ub[i] + QP_FEASIBILITY_TOL * (1.0 + fabs(c->ub[i]))) return 0;
    }
    return 1;
}

/* The box on the designed drive forces: -limit - u_g <= v <= limit - u_g at every free move,
 * u_g = distribute(y, 0) the gravity compensation, eq. (6) with F = 0. */
static void force_box(ssc_controller *c, const Terms *t) {
    double ug[3];
    int i;
    terms_distribute(t, 0.0, 0.0, ug);
    for (i = 0; i < SSC_COLS; i++) {
        const int col = i % 3;
        c->lb[i] = -ssc_force_limit[col] - ug[col];
        c->ub[i] = ssc_force_limit[col] - ug[col];
    }
}

/* (17)-(19) with lb <= V <= ub by the dual active-set QP on the QR of the stacked system,
 * warm-started from the previous step's active bounds moved one step on. */
static int criterion_bounded(ssc_controller *c, const double *free_resp, const double *w, double *v) {
    const qp_constraints con = {SSC_COLS, 0, c->lb, c->ub, NULL, NULL, NULL};
    qp_info info;
    int status;
    stacked_system(c, free_resp, w);
    info.status = 0, info.iterations = 0;
    info.n_active = qp_shift_active(c->active, c->upper, c->n_active, NV, SSC_COLS);
    status = qp_solve_least_squares(SSC_M, SSC_COLS, c->aug, SSC_M, &con, 10 * SSC_COLS + 10, NULL, NULL, NULL, 0,
                                    c->qp_x, c->active, c->upper, c->qp_mult, &info, c->qp_work, c->qp_iwork);
    c->n_active = status == QP_OPTIMAL ? info.n_active : 0;
    if (status != QP_OPTIMAL) return SSC_ERR_QP;
    memcpy(v, c->qp_x, (size_t)SSC_COLS * sizeof(double));
    return SSC_OK;
}
#endif /* SSC_BOUNDED */

/* The designed moves of one step into v: the ZOH model (10) (or (14)) and criterion (17)-(19). */
static int design_moves(ssc_controller *c, const Terms *t, const double a2[4], double bg[2][3],
                        const double *x, double *v) {
    double a[4][4], b[4][3], ap[36], bp[18];
    int rc;
    if (discrete_model(a2, bg, a, b) != 0) return SSC_ERR_SERIES;
    state_model(a, b, ap, bp);
#if SSC_BOUNDED
    force_box(c, t);
    rc = criterion_riccati(c, ap, bp, x, SSC_NUC, v);
    if (rc == SSC_OK && inside_box(c, v)) {
        c->n_active = 0; /* no bound active: the unbounded minimiser is the bounded one */
        return SSC_OK;
    }
    {
        const double yf[2] = {x[0], x[1]}, d[2] = {x[2], x[3]}; /* full actions: x = [y, y'] */
        if (markov(c, a2, bg, d, yf, c->free_resp, c->z, c->z + SSC_N * 2 * NV) != 0) return SSC_ERR_SERIES;
        return criterion_bounded(c, c->free_resp, c->w, v);
    }
#else
    (void)t;
    rc = criterion_riccati(c, ap, bp, x, 1, v);
    return rc;
#endif
}

/* Drive forces u (3) from the designed moves: u(k) = u(k-1) + du(k) (16) for the incremental GPC
 * (into action), then the distribution (6) or gravity compensation plus the drive forces. */
static void drive_forces(const Terms *t, const double designed[3], double action[3], double u[3]) {
    const double *act = designed;
    int i;
    if (SSC_INCREMENTAL) {
        for (i = 0; i < NV; i++) action[i] = action[i] + designed[i]; /* eq. (16) */
        if (NV == 3) terms_project_range(t, action); /* drop the null-space part of the summed increments */
        act = action;
    }
    if (NV == 2) {
        terms_distribute(t, act[0], act[1], u); /* eq. (6) */
    } else {
        terms_distribute(t, 0.0, 0.0, u); /* eq. (6) with F = 0, plus the designed drive forces */
        for (i = 0; i < 3; i++) u[i] = u[i] + act[i];
    }
}

/* ------------------------------------------------------------------- velocity estimate */
/* The estimator's update with p(k) = y and the model acceleration a(k-1) (zeros if none):
 * the "disturbance" estimate v(k) and its increment over the last period. */
static void velocity_update(ssc_controller *c, const double y[2], const double accel[2]) {
    const double ts = SSC_TS;
    double v[2] = {0.0, 0.0}, inc[2];
    int i, has_inc = 0;
    if (c->n_vel >= 1) {
        double acc[2];
        if (c->n_vel >= 2) /* d(k) from the second difference */
            for (i = 0; i < 2; i++)
                c->dist[i] = (y[i] - 2.0 * c->p1[i] + c->p2[i]) / (ts * ts) - 0.5 * (accel[i] + c->a_prev[i]);
        for (i = 0; i < 2; i++) {
            acc[i] = accel[i] + c->dist[i]; /* the acceleration over the last period */
            v[i] = (y[i] - c->p1[i]) / ts + 0.5 * ts * acc[i];
            inc[i] = ts * acc[i];
        }
        has_inc = 1;
    }
    for (i = 0; i < 2; i++) {
        c->increment[i] = has_inc ? inc[i] : v[i] - c->vel[i];
        c->p2[i] = c->p1[i], c->p1[i] = y[i], c->a_prev[i] = accel[i], c->vel[i] = v[i];
    }
    if (c->n_vel < 2) c->n_vel += 1;
}

/* The past positions the backward differences of (15) are taken from, y(k-1) and y(k-2), or,
 * with the model-based estimate, virtual ones whose differences are the estimates. 0, or an error. */
static int past_positions(ssc_controller *c, const double y[2], double p[2], double pp[2]) {
    const int nh = c->n_hist;
    double h0[2], h1[2];
    int i;
    memcpy(h0, c->y1, sizeof(h0));
    memcpy(h1, c->y2, sizeof(h1));
    memcpy(c->y2, c->y1, sizeof(h0)); /* the measured history moves on */
    memcpy(c->y1, y, sizeof(h0));
    if (c->n_hist < 2) c->n_hist += 1;
    if (SSC_VELOCITY_MODEL) {
        double accel[2] = {0.0, 0.0}, v_prev[2];
        if (nh > 0 && c->has_applied) { /* the model acceleration (4)-(5) under the forces applied */
            Terms t;
            const double vd0 = (y[0] - h0[0]) / SSC_TS, vd1 = (y[1] - h0[1]) / SSC_TS;
            if (model_terms(&ssc_model, y[0], y[1], &t) != 0) return SSC_ERR_REACH;
            terms_acceleration(&t, vd0, vd1, c->applied, accel);
        }
        memcpy(v_prev, c->vel, sizeof(v_prev));
        velocity_update(c, y, accel);
        if (nh >= 1) {
            double p1[2];
            for (i = 0; i < 2; i++) {
                if (SSC_INCREMENTAL) {
                    p1[i] = h0[i]; /* the position difference stays measured; its increment is estimated */
                    h1[i] = p1[i] - (y[i] - p1[i]) + SSC_TS * c->increment[i];
                } else {
                    p1[i] = y[i] - SSC_TS * c->vel[i];
                    h1[i] = p1[i] - SSC_TS * v_prev[i];
                }
            }
            memcpy(h0, p1, sizeof(h0));
        }
    }
    for (i = 0; i < 2; i++) {
        p[i] = nh >= 1 ? h0[i] : y[i];
        pp[i] = nh >= 2 ? h1[i] : p[i];
    }
    return SSC_OK;
}

/* ---------------------------------------------------------------------------- the step */
int ssc_step(ssc_controller *c, const double q[SSC_NQ], const double *w, const double *wd, const double *wdd,
             double u[SSC_NU]) {
    const double ts = SSC_TS;
    double y[2], p[2], pp[2], v0, v1, a2[4], bg[2][3], x[6], designed[3], action[3] = {0.0, 0.0, 0.0};
    Terms t;
    int i, rc;
    (void)wd;
    (void)wdd;
    if (forward_kinematics(ssc_sensor_legs, SSC_FK_TOL, SSC_FK_MAX_ITER, q, y) != 0) /* the platform sensor */
        return SSC_ERR_READING;
    memcpy(c->w, w, sizeof(c->w));
    if ((rc = past_positions(c, y, p, pp)) != SSC_OK) return rc;
    /* Backward differences: y'(k), and d2 of (15). */
    v0 = (y[0] - p[0]) / ts, v1 = (y[1] - p[1]) / ts;
    x[0] = y[0], x[1] = y[1], x[2] = v0, x[3] = v1, x[4] = x[5] = 0.0; /* X(k) of (10) */
    if (SSC_INCREMENTAL) { /* X(k) of (14): [y, y', (y'(k) - y'(k-1)) / Ts], eq. (15) */
        x[4] = (v0 - (p[0] - pp[0]) / ts) / ts;
        x[5] = (v1 - (p[1] - pp[1]) / ts) / ts;
    }
    if (model_terms(&ssc_model, y[0], y[1], &t) != 0) return SSC_ERR_REACH; /* eqs. (2)-(5) */
    linearized_model(&t, v0, v1, a2, bg);
    if ((rc = design_moves(c, &t, a2, bg, x, c->v)) != SSC_OK) return rc; /* eqs. (10)-(19) */
    designed[0] = c->v[0], designed[1] = c->v[1], designed[2] = NV == 3 ? c->v[2] : 0.0;
    if (SSC_INCREMENTAL) memcpy(action, c->action, sizeof(c->action));
    drive_forces(&t, designed, action, u);
    if (!isfinite(u[0] + u[1] + u[2])) return SSC_ERR_NONFINITE;
    if (SSC_INCREMENTAL) memcpy(c->action, action, sizeof(c->action));
    for (i = 0; i < 3; i++) /* as the drives apply it: clipped to their limits */
        c->applied[i] = fmin(fmax(u[i], -ssc_force_limit[i]), ssc_force_limit[i]);
    c->has_applied = 1;
    return SSC_OK;
}
