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
 * The model, the velocity part of the linearization, the series, the prediction and the stacked
 * system, the recursion and the QP are the compiled kernels' own C, copied (ssc_closed_form.h,
 * ssc_linearization.h, ssc_gpc_prediction.h, ssc_riccati.h, ssc_qp.h, with the plain Householder QR
 * of ssc_householder.h in place of LAPACK).
 * No allocation: every array is in ssc_controller (sizes from ssc_params.h).
 */
#include <math.h>
#include <string.h>

#include "ssc.h"
#include "ssc_closed_form.h"
#include "ssc_linearization.h"
#include "ssc_gpc_prediction.h"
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
/* The model at y(k) and its linearization: A2 of (7)-(9) and the input block Bg (2, NV) of B_c
 * (row-major, row stride 3). */
static void linearized_model(const Terms *t, double v0, double v1, double a2[4], double bg[6]) {
    double f_x[2];
    int i;
    terms_f(t, v0, v1, f_x);                        /* eq. (5) */
    velocity_matrix_2(t, v0, v1, f_x, SSC_EPS, a2); /* eqs. (7)-(9) */
    if (NV == 2) { /* B_c = [0; g(y)], eq. (5) */
        bg[0] = t->g11, bg[1] = t->g12, bg[3] = t->g12, bg[4] = t->g22;
        bg[2] = bg[5] = 0.0;
    } else { /* B_c = [0; g J^T]: drive forces beyond gravity compensation, eq. (4) */
        for (i = 0; i < 3; i++) {
            bg[i] = t->g11 * t->jq[i][0] + t->g12 * t->jq[i][1];
            bg[3 + i] = t->g12 * t->jq[i][0] + t->g22 * t->jq[i][1];
        }
    }
}

/* The constants of the prediction and the criterion (ssc_gpc_prediction.h), from ssc_params. */
static gpc_problem problem_of(void) {
    const gpc_problem g = {SSC_TS, SSC_N, SSC_NO, SSC_NUC, NV, SSC_INCREMENTAL, SSC_NUC < SSC_N && SSC_TAIL_HOLD,
                           SSC_SERIES_ORDER, SSC_SERIES_RADIUS, ssc_coef, SSC_ROWS_G, SSC_COLS, SSC_M, ssc_qy, ssc_qu,
                           ssc_qy_is_common, ssc_qy_common, ssc_qu_min, ssc_qu_sq, ssc_tol};
    return g;
}

/* ------------------------------------------------------------------------- criterion */
/* The first `count` moves of criterion (17)-(18) into v by the Riccati recursion: 0, or an error. */
static int criterion_riccati(ssc_controller *c, const gpc_problem *g, const double *ap, const double *bp,
                             const double *x, int count, double *v) {
    static const double c6[12] = {1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0}, c4[8] = {1, 0, 0, 0, 0, 1, 0, 0};
    const ric_dims d = {NX, NV, 2, SSC_N, SSC_NO, SSC_NUC, SSC_TAIL};
    if (!gpc_rank_certain(g, ap, bp)) return SSC_ERR_RANK;
    if (ric_solve(&d, ap, bp, SSC_INCREMENTAL ? c6 : c4, x, c->w, ssc_ric_qy, ssc_qu, count, v, c->ric_work,
                  NULL) != RIC_OK) /* geqrf NULL: householder_qr */
        return SSC_ERR_NONFINITE;
    return SSC_OK;
}

#if SSC_BOUNDED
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
static int criterion_bounded(ssc_controller *c, const gpc_problem *g, const double *free_resp, const double *w,
                             double *v) {
    const qp_constraints con = {SSC_COLS, 0, c->lb, c->ub, NULL, NULL, NULL};
    qp_info info;
    int status;
    gpc_stacked_system(g, c->z, free_resp, w, c->aug); /* eq. (19) */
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
static int design_moves(ssc_controller *c, const Terms *t, const double a2[4], const double bg[6],
                        const double *x, double *v) {
    const gpc_problem g = problem_of();
    double a[16], b[12], ap[36], bp[18];
    int rc;
    if (gpc_discrete_model(&g, a2, bg, a, b) != 0) return SSC_ERR_SERIES;
    gpc_state_model(&g, a, b, ap, bp);
#if SSC_BOUNDED
    force_box(c, t);
    rc = criterion_riccati(c, &g, ap, bp, x, SSC_NUC, v);
    if (rc == SSC_OK && qp_inside_box(SSC_COLS, c->lb, c->ub, v)) {
        c->n_active = 0; /* no bound active: the unbounded minimiser is the bounded one */
        return SSC_OK;
    }
    {
        const double yf[2] = {x[0], x[1]}, d[2] = {x[2], x[3]}; /* full actions: x = [y, y'] */
        if (gpc_markov(&g, a2, bg, d, yf, d, c->scratch, c->free_resp, c->z, c->z + SSC_N * 2 * NV) != 0)
            return SSC_ERR_SERIES; /* eqs. (11)-(12) */
        return criterion_bounded(c, &g, c->free_resp, c->w, v);
    }
#else
    (void)t;
    rc = criterion_riccati(c, &g, ap, bp, x, 1, v);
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
    double y[2], p[2], pp[2], v0, v1, a2[4], bg[6], x[6], designed[3], action[3] = {0.0, 0.0, 0.0};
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
