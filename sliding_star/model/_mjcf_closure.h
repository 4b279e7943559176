/* The compiled generic model's object and its loop closure: MuJoCo's position stage, Newton's
 * method on the loop residuals f(s) = 0 with the platform coordinates held (inverse kinematics,
 * warm-started from the recent configurations) and Gauss-Newton with the drive coordinates held
 * (forward kinematics), transcribing sliding_star.model.closure.LoopClosure step for step. Part of
 * sliding_star.model._mjcf_kernels: included once by _mjcf_kernels.c.
 *
 * Matrices are row-major unless named column-major (those handed to LAPACK). */
#ifndef SLIDING_STAR_MJCF_CLOSURE_H
#define SLIDING_STAR_MJCF_CLOSURE_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Largest number of platform coordinates and of drives the kernel takes (fixed buffers). */
#define MAX_OUTPUTS 8
#define MAX_DRIVES 64

/* The velocity-free terms at one closed configuration (sliding_star.model.terms.ClosedPoint). */
typedef struct {
    double *y;            /* (k,) platform position [m, rad] */
    double *s;            /* (nv,) joint coordinates, loops closed */
    double *r;            /* (nv, k) R = ds/dy, eq. (2) */
    double *inverse;      /* (no, no) column-major: the inverse of Phi_s's other columns */
    double *rest;         /* (nv,) forces at rest: qfrc_passive - qfrc_bias (general) or qfrc_bias */
    double *lever;        /* (P, 3) each connected point from its body's root subtree com [m] */
    double *rdot_map;     /* (m, k) Phi_s' s' -> its share -R^T M R' y' of (5) */
    double *reduced_mass; /* (k, k) R^T M R, eq. (3) */
    double *gravity;      /* (k,) F_g = R^T g_r, eq. (4) */
    double *drive_map;    /* (k, nu) R^T T, eq. (4) */
} Point;

typedef struct {
    PyObject_HEAD
    PyObject *model_obj, *data_obj, *fk_obj, *evaluation_type;
    const mjModel *m;
    mjData *d;  /* the evaluations' data */
    mjData *fk; /* the forward kinematics' data */
    int nv, k, nu, nm, no, nf, np, ne; /* coordinates, outputs, drives, kept rows, other, free, points (0: no
                                        * connects only), rows made */
    int light, general, sites;
    int *rows, *platform, *other, *drive, *free_, *body, *site, *root, *site_a, *site_b, *piv, *fk_piv;
    double *gear, *anchor, *home; /* home (nv,): where a closure without a guess starts */
    double closure_tol, step_tol, warm_radius, singular_gain, miss_limit, jacobian_step;
    int max_newton, max_warm, keep;
    Point *pool;         /* keep + 1 points: the recent ones and one being made */
    int *recent, n_recent, here; /* pool indices, most recent first; the point MuJoCo's data holds (-1: none) */
    int fk_valid;
    double *fk_s, *fk_gain, *fk_q; /* the last forward kinematics: s (nv), ds/dq (nv, nu), q (nu) */
    /* scratch */
    double *guess, *phi_o, *phi_y, *res, *x, *full_m, *mr, *g_r, *forces, *sd, *acc, *phi_dot, *work;
    double *fk_phi, *fk_lhs, *fk_lu, *fk_rhs, *fk_gain_rhs, *fk_gain_new;
    double *shifted, *dphi_one, *dphi_two; /* Phi_s' s' by differences: s + c s' (nv), two (m, nv) */
    double *doubles;
    int *ints;
} MjcfModel;

/* Largest |v_i| of n numbers; NaN if any is NaN (as numpy's max). */
static double max_abs(const double *v, int n) {
    double worst = 0.0;
    for (int i = 0; i < n; i++) {
        double a = fabs(v[i]);
        if (isnan(a)) return NAN;
        if (a > worst) worst = a;
    }
    return worst;
}

/* Largest |a_i - b_i| (NaN if any is NaN). */
static double max_distance(const double *a, const double *b, int n) {
    double worst = 0.0;
    for (int i = 0; i < n; i++) {
        double e = fabs(a[i] - b[i]);
        if (isnan(e)) return NAN;
        if (e > worst) worst = e;
    }
    return worst;
}

/* MuJoCo's position stage at s in data d, what the loops need (kinematics, com frames,
 * constraints; the whole stage where the model has contacts, tendons or flexes): 0, or -1 if
 * MuJoCo made another number of equality rows. */
static int position(MjcfModel *o, mjData *d, const double *s) {
    const mjModel *m = o->m;
    memcpy(d->qpos, s, (size_t)o->nv * sizeof(double));
    if (o->light) {
        api.kinematics(m, d);
        api.com_pos(m, d);
        api.make_constraint(m, d);
    } else {
        api.fwd_position(m, d);
    }
    if (d == o->d) o->here = -1;
    return d->ne == o->ne ? 0 : -1;
}

/* The kept loop residuals (m,) of data d into o->res. */
static void residual(MjcfModel *o, const mjData *d) {
    for (int i = 0; i < o->nm; i++) o->res[i] = d->efc_pos[o->rows[i]];
}

/* Phi_s's columns `cols` (count n) of the kept rows, column-major (m, n), into out. */
static void jacobian_columns(const MjcfModel *o, const mjData *d, const int *cols, int n, double *out) {
    const int nv = o->nv, nm = o->nm;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < nm; i++) out[j * nm + i] = d->efc_J[o->rows[i] * nv + cols[j]];
}

/* One Newton step on the other coordinates: o->res <- Phi_o^-1 f (LAPACK's dgesv), 0 or LAPACK's info. */
static int newton_step(MjcfModel *o) {
    int n = o->no, one = 1, info = 0;
    jacobian_columns(o, o->d, o->other, n, o->phi_o);
    api.dgesv(&n, &one, o->phi_o, &n, o->piv, o->res, &n, &info);
    return info;
}

/* Newton's method from a predicted start s near a solved configuration (LoopClosure._warm_newton):
 * 0 with s closed (the data there), or -1 if the residual does not halve at every update. */
static int warm_newton(MjcfModel *o, double *s) {
    double last = INFINITY;
    for (int it = 0; it < o->max_warm; it++) {
        if (position(o, o->d, s) < 0) return -1;
        residual(o, o->d);
        double worst = max_abs(o->res, o->nm);
        if (!(worst < 0.5 * last)) return -1;
        if (worst <= o->closure_tol) return 0;
        if (newton_step(o) != 0) return -1;
        for (int j = 0; j < o->no; j++) s[o->other[j]] -= o->res[j];
        last = worst;
    }
    return -1;
}

/* Newton's method on f(s) = 0 over the other coordinates (LoopClosure._close_loops): 0 with s
 * closed (the data there), or -1 where the reference raises (non-finite, singular, no convergence). */
static int close_loops(MjcfModel *o, double *s) {
    for (int it = 0; it < o->max_newton; it++) {
        if (position(o, o->d, s) < 0) return -1;
        residual(o, o->d);
        double worst = max_abs(o->res, o->nm);
        if (!isfinite(worst)) return -1;
        if (worst <= o->closure_tol) return 0;
        if (newton_step(o) != 0) return -1;
        double gain = max_abs(o->res, o->no);
        if (!isfinite(gain) || gain > o->singular_gain) return -1; /* solve_checked */
        for (int j = 0; j < o->no; j++) s[o->other[j]] -= o->res[j];
    }
    return -1;
}

/* The kept residuals from MuJoCo's kinematics alone at s (loops closed by <connect> between
 * sites: the difference of the two sites), into o->res (LoopClosure.site_residual). */
static void site_residual(MjcfModel *o, const double *s) {
    memcpy(o->fk->qpos, s, (size_t)o->nv * sizeof(double));
    api.kinematics(o->m, o->fk);
    for (int i = 0; i < o->nm; i++) o->res[i] = o->fk->site_xpos[o->site_a[i]] - o->fk->site_xpos[o->site_b[i]];
}

/* One full Gauss-Newton iteration of the forward kinematics at s: the normal equations
 * [J^T J | J^T Phi_q] (nf, nv) in fk_lhs, their LU in fk_lu and fk_piv, the step in fk_rhs.
 * 0, -1 (MuJoCo's rows) or LAPACK's info. */
static int fk_full_iteration(MjcfModel *o, const double *s) {
    const int nm = o->nm, nv = o->nv;
    int nf = o->nf, one = 1, info = 0;
    if (position(o, o->fk, s) < 0) return -1;
    residual(o, o->fk);
    double *phi = o->fk_phi; /* (m, nv) row-major, columns [free | drive] */
    for (int i = 0; i < nm; i++) {
        const double *row = o->fk->efc_J + (size_t)o->rows[i] * nv;
        for (int c = 0; c < nf; c++) phi[i * nv + c] = row[o->free_[c]];
        for (int c = 0; c < o->nu; c++) phi[i * nv + nf + c] = row[o->drive[c]];
    }
    for (int a = 0; a < nf; a++) {
        for (int c = 0; c < nv; c++) {
            double acc = 0.0;
            for (int i = 0; i < nm; i++) acc += phi[i * nv + a] * phi[i * nv + c];
            o->fk_lhs[a * nv + c] = acc;
        }
        double rhs = 0.0;
        for (int i = 0; i < nm; i++) rhs += phi[i * nv + a] * o->res[i];
        o->fk_rhs[a] = rhs;
    }
    for (int a = 0; a < nf; a++)
        for (int b = 0; b < nf; b++) o->fk_lu[b * nf + a] = o->fk_lhs[a * nv + b];
    api.dgesv(&nf, &one, o->fk_lu, &nf, o->fk_piv, o->fk_rhs, &nf, &info);
    return info;
}

/* The step with the last iteration's factorization at the site residual of s (no new Jacobian). */
static int fk_confirm_iteration(MjcfModel *o, const double *s) {
    const int nm = o->nm, nv = o->nv;
    int nf = o->nf, one = 1, info = 0;
    char trans = 'N';
    site_residual(o, s);
    for (int a = 0; a < nf; a++) {
        double rhs = 0.0;
        for (int i = 0; i < nm; i++) rhs += o->fk_phi[i * nv + a] * o->res[i];
        o->fk_rhs[a] = rhs;
    }
    api.dgetrs(&trans, &nf, &one, o->fk_lu, &nf, o->fk_piv, o->fk_rhs, &nf, &info);
    return info;
}

/* ds/dq (nv, nu) at the solution from the last factorization into fk_gain: identity drive rows,
 * free rows -(J^T J)^-1 J^T Phi_q; 0, or -1 (fk_gain kept) if singular. */
static int fk_gain(MjcfModel *o) {
    const int nv = o->nv, nu = o->nu;
    int nf = o->nf, nrhs = nu, info = 0;
    char trans = 'N';
    double *b = o->fk_gain_rhs; /* (nf, nu) column-major */
    for (int c = 0; c < nu; c++)
        for (int a = 0; a < nf; a++) b[c * nf + a] = o->fk_lhs[a * nv + nf + c];
    api.dgetrs(&trans, &nf, &nrhs, o->fk_lu, &nf, o->fk_piv, b, &nf, &info);
    if (info != 0) return -1;
    double *gain = o->fk_gain_new;
    memset(gain, 0, (size_t)nv * nu * sizeof(double));
    for (int c = 0; c < nu; c++) gain[o->drive[c] * nu + c] = 1.0;
    for (int a = 0; a < nf; a++)
        for (int c = 0; c < nu; c++) gain[o->free_[a] * nu + c] = -b[c * nf + a];
    if (!(max_abs(gain, nv * nu) <= o->singular_gain)) return -1;
    memcpy(o->fk_gain, gain, (size_t)nv * nu * sizeof(double));
    return 0;
}

/* Joint coordinates s (nv,) of drive positions q (nu,) by Gauss-Newton on the loop residuals
 * (LoopClosure.forward), warm-started from the last solution when the guess is near it: 0, or
 * -1 where the reference raises. */
static inline int forward_kinematics(MjcfModel *o, const double *q, const double *guess, double *s) {
    const int nv = o->nv, nu = o->nu, nf = o->nf;
    int warm = guess != NULL && o->fk_valid && max_distance(guess, o->fk_s, nv) <= o->warm_radius;
    if (warm) {
        for (int i = 0; i < nv; i++) {
            double acc = 0.0;
            for (int c = 0; c < nu; c++) acc += o->fk_gain[i * nu + c] * (q[c] - o->fk_q[c]);
            s[i] = o->fk_s[i] + acc; /* first-order prediction along ds/dq */
        }
    } else {
        memcpy(s, guess != NULL ? guess : o->home, (size_t)nv * sizeof(double));
    }
    for (int c = 0; c < nu; c++) s[o->drive[c]] = q[c];
    int factor = 0; /* whether the next iteration reuses the last factorization */
    for (int it = 0; it < o->max_newton; it++) {
        int info = factor ? fk_confirm_iteration(o, s) : fk_full_iteration(o, s);
        factor = factor ? 0 : o->sites;
        double size = max_abs(o->fk_rhs, nf);
        if (info != 0 || !(size <= o->singular_gain)) return -1;
        for (int a = 0; a < nf; a++) s[o->free_[a]] -= o->fk_rhs[a];
        if (size <= o->step_tol) {
            if (max_abs(o->res, o->nm) > o->miss_limit) return -1;
            int keep_gain = it == 0 && o->fk_valid && guess != NULL; /* the prediction was right */
            if (!keep_gain && fk_gain(o) < 0) return -1;
            memcpy(o->fk_s, s, (size_t)nv * sizeof(double));
            memcpy(o->fk_q, q, (size_t)nu * sizeof(double));
            o->fk_valid = 1;
            return 0;
        }
    }
    return -1;
}

#endif
