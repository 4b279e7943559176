/*
 * The velocity estimates of controllers/velocity.py (VelocityEstimator) and the virtual past
 * positions the GPC hands to its backward differences (controllers.gpc_controller.GPC
 * ._virtual_history, ._applied), in plain C on fixed structures: the state estimate of the
 * compiled GPC steps. Header-only, no Python API, no allocation; every operation in the order
 * of the Python reference (the same numbers, tests/test_velocity.py and the lockstep tests).
 *
 * Use, once per step (the model acceleration is the caller's: each kernel has its own model):
 *   const double *u = est_applied_before(&e, age);    // the forces over the period before the reading, or NULL
 *   if (u != NULL) { est_difference(&e, y, vd); a = model acceleration at (y, vd) under u; }
 *   est_update(&e, y, u != NULL ? a : NULL, incremental);   // the estimate, e.hist / e.n_hist
 *   ... the step on y(k), e.hist[0], e.hist[1] ...
 *   est_record(&e, u_out);                           // the forces applied, clipped to the limits
 */
#ifndef SLIDING_STAR_ESTIMATE_H
#define SLIDING_STAR_ESTIMATE_H

#include <math.h>
#include <string.h>

#define EST_MAX_N 8       /* coordinates (platform outputs) */
#define EST_MAX_INPUTS 64 /* drives */
#define EST_MAX_DELAY 20  /* controllers.delay.MAX_DELAY */

/* controllers.velocity.ESTIMATES, in order. */
enum { EST_DIFFERENCE = 0, EST_HALF_STEP = 1, EST_OBSERVER = 2, EST_DISTURBANCE = 3 };

typedef struct {
    int kind, n, nu;
    double ts, gain[2];                         /* observer gain L (observer only) */
    double limit[EST_MAX_INPUTS];               /* drive limits the applied forces are clipped to */
    int seen;                                   /* readings before this one, at most 2 */
    double prev[EST_MAX_N], prev2[EST_MAX_N];   /* y(k-1), y(k-2) */
    double a_prev[EST_MAX_N];                   /* the model acceleration of the last update */
    double d[EST_MAX_N];                        /* "disturbance": d(k) */
    double v[EST_MAX_N];                        /* the last estimate v(k) */
    double increment[EST_MAX_N];                /* v(k) - v(k-1) (Ts â(k-1) for "disturbance") */
    double x[2 * EST_MAX_N];                    /* observer state [p, v] */
    int has_x;
    double applied[(EST_MAX_DELAY + 1) * EST_MAX_INPUTS]; /* forces applied, oldest first */
    int n_applied;
    double hist[2][EST_MAX_N]; /* the past positions of this reading's backward differences */
    int n_hist;
} Estimate;

/* A fresh estimate (VelocityEstimator.reset, GPC.reset): 0, or -1 if the sizes are out of range. */
static int est_init(Estimate *e, int kind, int n, int nu, double ts, const double gain[2], const double *limit) {
    if (kind < EST_DIFFERENCE || kind > EST_DISTURBANCE || n < 1 || n > EST_MAX_N || nu < 1 || nu > EST_MAX_INPUTS)
        return -1;
    memset(e, 0, sizeof(*e));
    e->kind = kind, e->n = n, e->nu = nu, e->ts = ts;
    e->gain[0] = gain[0], e->gain[1] = gain[1];
    memcpy(e->limit, limit, (size_t)nu * sizeof(double));
    return 0;
}

/* Whether the estimate uses the model acceleration (VelocityEstimator.uses_model). */
static int est_uses_model(const Estimate *e) { return e->kind != EST_DIFFERENCE; }

/* The forces applied over the period before a reading `age` samples old (nu,), or NULL where the
 * estimate takes no model acceleration (the first reading, too few steps, "difference"). */
static const double *est_applied_before(const Estimate *e, int age) {
    if (!est_uses_model(e) || e->seen == 0 || e->n_applied <= age) return NULL;
    return e->applied + (size_t)(e->n_applied - 1 - age) * e->nu;
}

/* The backward difference (y - y(k-1)) / Ts (n,) the model acceleration is evaluated at. */
static void est_difference(const Estimate *e, const double *y, double *vd) {
    for (int i = 0; i < e->n; i++) vd[i] = (y[i] - e->prev[i]) / e->ts;
}

/* The observer's update (VelocityEstimator._update_observer) into v. */
static void est_observer(Estimate *e, const double *p, const double *a, double *v) {
    const int n = e->n;
    const double ts = e->ts, half = 0.5 * ts * ts;
    if (!e->has_x) {
        for (int i = 0; i < n; i++) e->x[i] = p[i], e->x[n + i] = 0.0, v[i] = 0.0;
        e->has_x = 1;
        return;
    }
    for (int i = 0; i < n; i++) {
        const double x_p = e->x[i] + ts * e->x[n + i] + half * a[i]; /* prediction */
        const double v_p = e->x[n + i] + ts * a[i];
        const double innovation = p[i] - x_p;
        e->x[i] = x_p + e->gain[0] * innovation;
        e->x[n + i] = v_p + e->gain[1] * innovation;
        v[i] = e->x[n + i];
    }
}

/* The estimate v(k) of VelocityEstimator.update from p(k) = y and the model acceleration a(k-1)
 * (n,), or NULL for none (zero), into e->v and e->increment. */
static void est_velocity(Estimate *e, const double *p, const double *accel) {
    const int n = e->n;
    const double ts = e->ts;
    double a[EST_MAX_N], v[EST_MAX_N];
    for (int i = 0; i < n; i++) a[i] = accel != NULL ? accel[i] : 0.0;
    int have_increment = 0;
    if (e->kind == EST_OBSERVER) {
        est_observer(e, p, a, v);
    } else if (e->seen == 0) {
        for (int i = 0; i < n; i++) v[i] = 0.0;
    } else if (e->kind == EST_DIFFERENCE) {
        for (int i = 0; i < n; i++) v[i] = (p[i] - e->prev[i]) / ts; /* eq. (15) */
    } else if (e->kind == EST_HALF_STEP) {
        for (int i = 0; i < n; i++) v[i] = (p[i] - e->prev[i]) / ts + 0.5 * ts * a[i];
    } else { /* "disturbance" */
        for (int i = 0; i < n; i++) {
            if (e->seen >= 2) /* d(k) from the second difference */
                e->d[i] = (p[i] - 2.0 * e->prev[i] + e->prev2[i]) / (ts * ts) - 0.5 * (a[i] + e->a_prev[i]);
            const double acc = a[i] + e->d[i]; /* â(k-1) */
            v[i] = (p[i] - e->prev[i]) / ts + 0.5 * ts * acc;
            e->increment[i] = ts * acc;
        }
        have_increment = 1;
    }
    for (int i = 0; i < n; i++) {
        if (!have_increment) e->increment[i] = v[i] - e->v[i];
        e->v[i] = v[i];
        e->a_prev[i] = a[i];
    }
}

/* One reading y (n,): the estimate, then the past positions [p1, p2] whose backward differences
 * from y are the estimate (GPC._virtual_history): full actions p1 = y - Ts v(k), p2 = p1 - Ts
 * v(k-1); increments p1 = y(k-1), p2 = p1 - (y - p1) + Ts (v(k) - v(k-1)). With "difference" the
 * readings themselves. Into e->hist (e->n_hist of them: the readings before, at most 2). */
static void est_update(Estimate *e, const double *y, const double *accel, int incremental) {
    const int n = e->n;
    const double ts = e->ts;
    double v_prev[EST_MAX_N];
    memcpy(v_prev, e->v, sizeof(v_prev));
    if (est_uses_model(e)) est_velocity(e, y, accel);
    e->n_hist = e->seen;
    for (int i = 0; i < n; i++) {
        if (!est_uses_model(e)) {
            e->hist[0][i] = e->prev[i], e->hist[1][i] = e->prev2[i];
        } else if (incremental) {
            const double p1 = e->prev[i];
            e->hist[0][i] = p1, e->hist[1][i] = p1 - (y[i] - p1) + ts * e->increment[i];
        } else {
            const double p1 = y[i] - ts * e->v[i];
            e->hist[0][i] = p1, e->hist[1][i] = p1 - ts * v_prev[i];
        }
        e->prev2[i] = e->prev[i];
        e->prev[i] = y[i];
    }
    if (e->seen < 2) e->seen++;
}

/* The forces u (nu,) of this step as the drives apply them, clipped to their limits, kept for
 * the model acceleration of the next readings (the last EST_MAX_DELAY + 1). */
static void est_record(Estimate *e, const double *u) {
    if (!est_uses_model(e)) return;
    const int nu = e->nu;
    if (e->n_applied == EST_MAX_DELAY + 1) {
        memmove(e->applied, e->applied + nu, (size_t)EST_MAX_DELAY * nu * sizeof(double));
        e->n_applied--;
    }
    double *row = e->applied + (size_t)e->n_applied * nu;
    for (int i = 0; i < nu; i++) row[i] = fmin(fmax(u[i], -e->limit[i]), e->limit[i]);
    e->n_applied++;
}

#endif
