/*
 * One step of the GPC (full control actions (10)-(12), (17)-(19), or increments (13)-(16)) for a
 * robot given as an MJCF, every parameter baked into ssc_params.h / ssc_params.c:
 *
 *   the platform position y(k) from the encoders (the sensor's Gauss-Newton on the loops); the
 *   nominal model at y(k) (ssc_gmodel.c: the loops closed from the last configuration); the
 *   velocity estimate ("disturbance" or "difference"); the difference linearization (7)-(9);
 *   the exact ZOH model (10) by its power series (or (14)); criterion (17)-(19) by the
 *   square-root Riccati recursion; the distribution (6).
 *
 * No allocation: every array is in ssc_controller or on the stack (sizes from ssc_params.h).
 */
#include <math.h>
#include <string.h>

#include "ssc.h"
#include "ssc_gmodel.h"
#if SSC_RICCATI
#include "ssc_riccati.h"
#endif
#if SSC_BOUNDED
#include "ssc_qp.h"
#endif

#define K SSC_NY
#define ND SSC_NDESIGN
#define NX (SSC_INCREMENTAL ? 3 * K : 2 * K)
#define MAX_ORDER 16      /* largest order of the series of phi2 */
#define SERIES_RADIUS 0.5 /* largest |alpha|_1 of the series */

void ssc_reset(ssc_controller *c) {
    memset(c, 0, sizeof(*c));
    memcpy(c->s_model, ssc_qpos0, sizeof(c->s_model));
    memcpy(c->s_sensor, ssc_qpos0, sizeof(c->s_sensor));
    ssc_warm_init(&c->warm);
    ssc_sensor_init(&c->sensor, &c->warm);
}

int ssc_init(ssc_controller *c) {
    ssc_reset(c);
    return SSC_OK;
}

/* A2 (K x K, row-major) of (7)-(8) at y' = yd: column i is the difference of f between y' with
 * components 0 ... i-1 zeroed and with 0 ... i zeroed, over y'_i (a component below eps replaced
 * by eps in its own difference). */
static void velocity_matrix(const ssc_gpoint *p, const double yd[K], double a2[K * K]) {
    double v[K], f_hi[K], f_lo[K], hi[K];
    int i, r;
    memcpy(v, yd, sizeof(v));
    ssc_gmodel_f(p, v, f_hi);
    for (i = 0; i < K; i++) {
        double den = v[i];
        if (fabs(v[i]) < SSC_EPS) { /* zero replaced by eps in its own difference */
            double probe[K];
            memcpy(probe, v, sizeof(v));
            probe[i] = SSC_EPS;
            ssc_gmodel_f(p, probe, hi);
            den = SSC_EPS;
        } else {
            memcpy(hi, f_hi, sizeof(hi));
        }
        v[i] = 0.0;
        ssc_gmodel_f(p, v, f_lo); /* zero at y' = 0 */
        for (r = 0; r < K; r++) a2[r * K + i] = (hi[r] - f_lo[r]) / den; /* eq. (8) */
        memcpy(f_hi, f_lo, sizeof(f_hi));
    }
}

/* The ZOH model (10): A = [[I, Ts phi1], [0, exp(alpha)]], B = [[Ts^2 phi2 Bg], [Ts phi1 Bg]],
 * alpha = A2 Ts, by the power series cut where phi2's remainder drops below 1e-18 relative;
 * packed into the criterion's model (NX states: (10), or (14) [[I, C A Ts], [0, A]],
 * [[C B], [B / Ts]]). 0, or -1 beyond the series radius. */
static int discrete_model(const double a2[K * K], const double *bg, double *ap, double *bp) {
    const double ts = SSC_TS;
    double alpha[K * K], power[K * K], next[K * K], phi1[K * K], phi2[K * K], ex[K * K], norm = 0.0, term, fact = 1.0;
    double a[2 * K][2 * K], b[2 * K][ND];
    int i, j, l, m, order = 0;
    for (j = 0; j < K; j++) { /* |alpha|_1 */
        double col = 0.0;
        for (i = 0; i < K; i++) col += fabs(a2[i * K + j] * ts);
        norm = fmax(norm, col);
    }
    for (i = 0; i < K * K; i++) alpha[i] = a2[i] * ts;
    if (!(norm <= SERIES_RADIUS)) return -1;
    term = norm / 6.0; /* norm^(order+1) / (order+3)! */
    while (order < MAX_ORDER && term > 0.5e-18) {
        order += 1;
        term *= norm / (order + 3);
    }
    for (i = 0; i < K * K; i++) power[i] = (i % (K + 1)) == 0 ? 1.0 : 0.0, phi1[i] = phi2[i] = ex[i] = 0.0;
    for (m = 0; m <= order; m++) { /* sum of alpha^m / (m + j)!, j = 0, 1, 2 */
        for (i = 0; i < K * K; i++) {
            ex[i] += power[i] / fact;
            phi1[i] += power[i] / (fact * (m + 1));
            phi2[i] += power[i] / (fact * (m + 1) * (m + 2));
        }
        for (i = 0; i < K; i++)
            for (j = 0; j < K; j++) {
                double acc = 0.0;
                for (l = 0; l < K; l++) acc += power[i * K + l] * alpha[l * K + j];
                next[i * K + j] = acc;
            }
        memcpy(power, next, sizeof(power));
        fact *= m + 1;
    }
    memset(a, 0, sizeof(a));
    for (i = 0; i < K; i++) {
        a[i][i] = 1.0;
        for (j = 0; j < K; j++) a[i][K + j] = ts * phi1[i * K + j], a[K + i][K + j] = ex[i * K + j];
        for (j = 0; j < ND; j++) {
            double s2 = 0.0, s1 = 0.0;
            for (l = 0; l < K; l++) s2 += phi2[i * K + l] * bg[l * ND + j], s1 += phi1[i * K + l] * bg[l * ND + j];
            b[i][j] = ts * ts * s2, b[K + i][j] = ts * s1;
        }
    }
    memset(ap, 0, sizeof(double) * NX * NX);
    if (SSC_INCREMENTAL) {
        for (i = 0; i < K; i++) ap[i * NX + i] = 1.0;
        for (i = 0; i < K; i++)
            for (j = 0; j < 2 * K; j++) ap[i * NX + K + j] = a[i][j] * ts;
        for (i = 0; i < 2 * K; i++)
            for (j = 0; j < 2 * K; j++) ap[(K + i) * NX + K + j] = a[i][j];
        for (j = 0; j < ND; j++) {
            for (i = 0; i < K; i++) bp[i * ND + j] = b[i][j];
            for (i = 0; i < 2 * K; i++) bp[(K + i) * ND + j] = b[i][j] / ts;
        }
    } else {
        for (i = 0; i < 2 * K; i++) {
            for (j = 0; j < 2 * K; j++) ap[i * NX + j] = a[i][j];
            for (j = 0; j < ND; j++) bp[i * ND + j] = b[i][j];
        }
    }
    return 0;
}

#if SSC_BOUNDED
/* The prediction (11)-(12) on the packed model (ap, bp), C = [I 0]: the free response C A^j x,
 * j = 1 ... N, into fr (N K), the Markov parameters H_j = C A^(j-1) B by input column into h
 * (h[c K N + K (j-1) + r] = H_j[r][c], the columns of G) and their running sums into hs. */
static void prediction(const double *ap, const double *bp, const double *x, double *fr, double *h, double *hs) {
    double xa[NX], xn[NX], pb[NX][ND], pn[NX][ND], sum[K][ND];
    int j, r, c, l;
    memcpy(xa, x, sizeof(xa));
    for (r = 0; r < NX; r++)
        for (c = 0; c < ND; c++) pb[r][c] = bp[r * ND + c];
    for (r = 0; r < K; r++)
        for (c = 0; c < ND; c++) sum[r][c] = 0.0;
    for (j = 1; j <= SSC_N; j++) {
        for (r = 0; r < K; r++)
            for (c = 0; c < ND; c++) {
                sum[r][c] += pb[r][c];
                h[c * K * SSC_N + K * (j - 1) + r] = pb[r][c];
                hs[c * K * SSC_N + K * (j - 1) + r] = sum[r][c];
            }
        for (r = 0; r < NX; r++) { /* x_j = A x_(j-1); P_(j+1) = A P_j */
            double acc = 0.0;
            for (l = 0; l < NX; l++) acc += ap[r * NX + l] * xa[l];
            xn[r] = acc;
            for (c = 0; c < ND; c++) {
                acc = 0.0;
                for (l = 0; l < NX; l++) acc += ap[r * NX + l] * pb[l][c];
                pn[r][c] = acc;
            }
        }
        memcpy(xa, xn, sizeof(xa));
        memcpy(pb, pn, sizeof(pb));
        for (r = 0; r < K; r++) fr[K * (j - 1) + r] = xa[r];
    }
}

/* The stacked system (19) [Qy G M | Qy (w - f); Qu | 0] into c->aug (column-major, M x (COLS + 1)):
 * column (l, ci) of G M is input ci's column of H shifted down by l blocks (the running sums in
 * the last column when the moves are held beyond N_u), from output block N_o on, eqs. (12), (17). */
static void stacked_system(ssc_controller *c, const double *fr, const double *w) {
    const int rg = SSC_ROWS_G, cols = SSC_COLS, m = SSC_M, r0 = SSC_NO * K, n = SSC_N;
    const int held = SSC_NUC < SSC_N && SSC_TAIL_HOLD;
    double *rhs = c->aug + (size_t)cols * m;
    int col, r;
    for (col = 0; col < cols; col++) {
        const int l = col / ND, ci = col % ND;
        const double *src = c->z + ((l == SSC_NUC - 1 && held) ? n * K * ND : 0) + ci * K * n;
        double *dst = c->aug + (size_t)col * m;
        for (r = 0; r < rg; r++) { /* output row r0 + r: block i, component r % K */
            const int i = (r0 + r) / K;
            dst[r] = i >= l ? ssc_qy[r] * src[r0 + r - K * l] : 0.0;
        }
        for (r = 0; r < cols; r++) dst[rg + r] = 0.0; /* [Qu | 0] below, eq. (19) */
        dst[rg + col] = ssc_qu[col];
    }
    for (r = 0; r < rg; r++) rhs[r] = ssc_qy[r] * (w[r0 + r] - fr[r0 + r]); /* Qy (w - f), eq. (19) */
    for (r = 0; r < cols; r++) rhs[rg + r] = 0.0;
}

/* (17)-(19) with the drive inputs in their box, -limit - u_g <= v <= limit - u_g (u_g the gravity
 * compensation, eq. (6) with F = 0), by the dual active-set QP on the QR of the stacked system,
 * warm-started from the previous step's active bounds moved one step on. */
static int criterion_bounded(ssc_controller *c, const ssc_gpoint *pt, const double *ap, const double *bp,
                             const double *x, double *v) {
    const qp_constraints con = {SSC_COLS, 0, c->lb, c->ub, NULL, NULL, NULL};
    double ug[SSC_NU], zero[K];
    qp_info info;
    int i, status;
    for (i = 0; i < K; i++) zero[i] = 0.0;
    ssc_gmodel_distribute(pt, zero, ug);
    for (i = 0; i < SSC_COLS; i++) {
        c->lb[i] = -ssc_force_limit[i % ND] - ug[i % ND];
        c->ub[i] = ssc_force_limit[i % ND] - ug[i % ND];
    }
    prediction(ap, bp, x, c->free_resp, c->z, c->z + SSC_N * K * ND); /* eqs. (11)-(12) */
    stacked_system(c, c->free_resp, c->w);
    info.status = 0, info.iterations = 0;
    info.n_active = qp_shift_active(c->active, c->upper, c->n_active, ND, SSC_COLS);
    status = qp_solve_least_squares(SSC_M, SSC_COLS, c->aug, SSC_M, &con, 10 * SSC_COLS + 10, NULL, NULL, NULL, 0,
                                    c->qp_x, c->active, c->upper, c->qp_mult, &info, c->qp_work, c->qp_iwork);
    c->n_active = status == QP_OPTIMAL ? info.n_active : 0;
    if (status != QP_OPTIMAL) return SSC_ERR_QP;
    memcpy(v, c->qp_x, sizeof(double) * ND);
    return SSC_OK;
}
#else
/* (17)-(19) by the square-root Riccati recursion (SSC_RICCATI: the unbounded GPC; the bounded one
 * solves the QP alone): the first move into c->v. */
static int criterion_riccati(ssc_controller *c, const double *ap, const double *bp, const double *x) {
    static const ric_dims dims = {NX, ND, K, SSC_N, SSC_NO, SSC_NUC, SSC_TAIL};
    double cm[K * NX];
    int i;
    for (i = 0; i < K * NX; i++) cm[i] = (i % (NX + 1)) == 0 ? 1.0 : 0.0; /* C = [I 0] */
    if (ric_solve(&dims, ap, bp, cm, x, c->w, ssc_ric_qy, ssc_qu, 1, c->v, c->ric_work, NULL) != RIC_OK)
        return SSC_ERR_NONFINITE; /* geqrf NULL: householder_qr */
    return SSC_OK;
}
#endif /* SSC_BOUNDED */

/* The estimator's update with p(k) = y and the model acceleration a(k-1) (zeros if none): the
 * "disturbance" estimate v(k) and its increment over the last period. */
static void velocity_update(ssc_controller *c, const double y[K], const double accel[K]) {
    const double ts = SSC_TS;
    double v[K], inc[K];
    int i, has_inc = 0;
    for (i = 0; i < K; i++) v[i] = 0.0;
    if (c->n_vel >= 1) {
        if (c->n_vel >= 2) /* d(k) from the second difference */
            for (i = 0; i < K; i++)
                c->dist[i] = (y[i] - 2.0 * c->p1[i] + c->p2[i]) / (ts * ts) - 0.5 * (accel[i] + c->a_prev[i]);
        for (i = 0; i < K; i++) {
            const double acc = accel[i] + c->dist[i]; /* the acceleration over the last period */
            v[i] = (y[i] - c->p1[i]) / ts + 0.5 * ts * acc;
            inc[i] = ts * acc;
        }
        has_inc = 1;
    }
    for (i = 0; i < K; i++) {
        c->increment[i] = has_inc ? inc[i] : v[i] - c->vel[i];
        c->p2[i] = c->p1[i], c->p1[i] = y[i], c->a_prev[i] = accel[i], c->vel[i] = v[i];
    }
    if (c->n_vel < 2) c->n_vel += 1;
}

/* y(k-1), y(k-2) of the backward differences of (15), or with the model-based estimate virtual
 * positions whose differences are the estimates; pt: the model at y(k). */
static void past_positions(ssc_controller *c, const ssc_gpoint *pt, const double y[K], double p[K], double pp[K]) {
    const int nh = c->n_hist;
    double h0[K], h1[K];
    int i;
    memcpy(h0, c->y1, sizeof(h0));
    memcpy(h1, c->y2, sizeof(h1));
    memcpy(c->y2, c->y1, sizeof(h0)); /* the measured history moves on */
    memcpy(c->y1, y, sizeof(h0));
    if (c->n_hist < 2) c->n_hist += 1;
    if (SSC_VELOCITY_MODEL) {
        double accel[K], v_prev[K];
        for (i = 0; i < K; i++) accel[i] = 0.0;
        if (nh > 0 && c->has_applied) { /* the model acceleration (4)-(5) under the inputs applied */
            double vd[K];
            for (i = 0; i < K; i++) vd[i] = (y[i] - h0[i]) / SSC_TS;
            ssc_gmodel_acceleration(pt, vd, c->applied, accel);
        }
        memcpy(v_prev, c->vel, sizeof(v_prev));
        velocity_update(c, y, accel);
        if (nh >= 1)
            for (i = 0; i < K; i++) {
                const double p1 = SSC_INCREMENTAL ? h0[i] : y[i] - SSC_TS * c->vel[i];
                h1[i] = SSC_INCREMENTAL ? p1 - (y[i] - p1) + SSC_TS * c->increment[i] : p1 - SSC_TS * v_prev[i];
                h0[i] = p1;
            }
    }
    for (i = 0; i < K; i++) {
        p[i] = nh >= 1 ? h0[i] : y[i];
        pp[i] = nh >= 2 ? h1[i] : p[i];
    }
}

/* Drive inputs u from the designed moves: u(k) = u(k-1) + du(k) (16) for the incremental GPC
 * (into action), then the distribution (6) or gravity compensation plus the designed inputs. */
static void drive_inputs(ssc_controller *c, const ssc_gpoint *pt, const double *designed, double u[SSC_NU]) {
    double moved[ND], l[K], b[K], zero[K];
    int i, j;
    for (i = 0; i < ND; i++) moved[i] = SSC_INCREMENTAL ? c->action[i] + designed[i] : designed[i]; /* eq. (16) */
    for (i = 0; i < K; i++) zero[i] = 0.0;
#if SSC_DESIGN_FORCE
    (void)b, (void)l, (void)zero, (void)j;
    ssc_gmodel_distribute(pt, moved, u); /* eq. (6) */
#else
    {
        ssc_gmodel_distribute(pt, zero, u); /* eq. (6) with F = 0: gravity compensation */
        if (SSC_INCREMENTAL) { /* the summed increments re-projected on range(J) */
            for (i = 0; i < K; i++) {
                double acc = 0.0;
                for (j = 0; j < SSC_NU; j++) acc += pt->jac[j][i] * moved[j];
                b[i] = acc;
            }
            ssc_gmodel_solve_normal(pt, b, l);
            for (j = 0; j < SSC_NU; j++) {
                double acc = 0.0;
                for (i = 0; i < K; i++) acc += pt->jac[j][i] * l[i];
                moved[j] = acc;
            }
        }
        for (i = 0; i < SSC_NU; i++) u[i] += moved[i];
    }
#endif
    if (SSC_INCREMENTAL) memcpy(c->action, moved, sizeof(moved));
}

int ssc_step(ssc_controller *c, const double q[SSC_NQ], const double *w, const double *wd, const double *wdd,
             double u[SSC_NU]) {
    const double ts = SSC_TS;
    double y[K], p[K], pp[K], vk[K], a2[K * K], bg[K * ND], x[3 * K], ap[NX * NX], bp[NX * ND];
    ssc_gpoint pt;
    int i, j, l;
    (void)wd;
    (void)wdd;
    for (i = 0; i < SSC_NQ; i++)
        if (!isfinite(q[i])) return SSC_ERR_READING;
    if (ssc_sensor_read(&c->sensor, q, c->s_sensor) != 0) return SSC_ERR_READING; /* the platform sensor */
    for (i = 0; i < K; i++) y[i] = c->s_sensor[ssc_platform[i]];
    { /* the model at y(k), eqs. (2)-(5): warm-started as the estimate's model call (no guess) or the
       * step's (the last evaluation's configuration) */
        const int estimate = SSC_BOUNDED || (SSC_VELOCITY_MODEL && c->n_hist > 0 && c->has_applied);
        if (ssc_gmodel_point_warm(&c->warm, y, estimate || !c->has_model ? NULL : c->s_model, &pt) != 0)
            return SSC_ERR_REACH;
    }
    memcpy(c->s_model, pt.s, sizeof(c->s_model));
    c->has_model = 1;
    memcpy(c->w, w, sizeof(c->w));
    past_positions(c, &pt, y, p, pp);
    for (i = 0; i < K; i++) { /* X(k) of (10), or of (14): [y, y', (y'(k) - y'(k-1)) / Ts], eq. (15) */
        vk[i] = (y[i] - p[i]) / ts;
        x[i] = y[i], x[K + i] = vk[i];
        if (SSC_INCREMENTAL) x[2 * K + i] = (vk[i] - (p[i] - pp[i]) / ts) / ts;
    }
    velocity_matrix(&pt, vk, a2); /* eqs. (7)-(9) */
    for (i = 0; i < K; i++) /* B_c = [0; g] (force), or [0; g J^T] (drive inputs), eqs. (4)-(5) */
        for (j = 0; j < ND; j++) {
            double acc = 0.0;
#if SSC_DESIGN_FORCE
            acc = pt.g[i][j];
            (void)l;
#else
            for (l = 0; l < K; l++) acc += pt.g[i][l] * pt.jac[j][l];
#endif
            bg[i * ND + j] = acc;
        }
    if (discrete_model(a2, bg, ap, bp) != 0) return SSC_ERR_SERIES; /* eq. (10) or (14) */
#if SSC_BOUNDED
    if ((i = criterion_bounded(c, &pt, ap, bp, x, c->v)) != SSC_OK) return i; /* eqs. (11)-(19), bounded */
#else
    if ((i = criterion_riccati(c, ap, bp, x)) != SSC_OK) return i; /* eqs. (17)-(19) */
#endif
    drive_inputs(c, &pt, c->v, u);
    for (i = 0; i < SSC_NU; i++)
        if (!isfinite(u[i])) return SSC_ERR_NONFINITE;
    for (i = 0; i < SSC_NU; i++) /* as the drives apply it: clipped to their limits */
        c->applied[i] = fmin(fmax(u[i], -ssc_force_limit[i]), ssc_force_limit[i]);
    c->has_applied = 1;
    return SSC_OK;
}
