/*
 * _qp.h: the dual active-set QP of controllers/qp.py (Goldfarb-Idnani on the factor R), in C.
 *
 *     min_v 1/2 ||S v - r||^2  subject to  lb <= v <= ub,  lo <= D v <= hi
 *
 * with S (m x n, m >= n) of full column rank: the stacked system of the criterion (19) of
 * "Predictive Control of Redundant Parallel Robots and Trajectory Planning" with bounds on the
 * drive forces (box), on their increments or on the predicted outputs (rows of D).
 *
 * Header only, every function static, no Python API, no allocation: the caller provides the
 * workspace (qp_work_doubles / qp_work_ints) and, optionally, LAPACK's dgeqrf as a function
 * pointer (the one SciPy ships, from scipy.linalg.cython_lapack; NULL: the plain Householder QR of
 * _householder.h). Everything else is plain loops on column-major arrays, C99 and libm only:
 * sliding-star export-c copies this file into the exported C (ssc_qp.h; its QR: geqrf NULL).
 * The algorithm, its order of operations, tolerances and status codes are those of the Python
 * reference controllers/qp.py (solve_triangular_qp, solve_least_squares_qp); the tests
 * compare the two. Constraint k in 0 ... n-1 is the box on v_k, k in n ... n+p-1 row k-n of D;
 * an active constraint sits at its lower side (upper[i] = 0) or its upper side (upper[i] = 1).
 *
 * Entry points:
 *   qp_solve_triangular  from R (upper triangular) and the unconstrained minimiser v0
 *                        (what the unbounded GPC solve already has);
 *   qp_solve_least_squares  from [S | r]: one QR, one back substitution, then the above.
 */
#ifndef SLIDING_STAR_QP_H
#define SLIDING_STAR_QP_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "_householder.h"

enum {
    QP_OPTIMAL = 0,
    QP_INFEASIBLE = 1,       /* the constraints have no common point (a dual ray was found) */
    QP_ITERATION_LIMIT = 2,  /* max_iter additions and drops without reaching the optimum */
    QP_SINGULAR = 3,         /* R numerically singular, or a value turned non-finite */
    QP_INVALID = 4           /* a warm-start index repeated or out of range (C only) */
};

/* A violated constraint: normalised slack below -QP_FEASIBILITY_TOL (1 + |bound|). */
#define QP_FEASIBILITY_TOL 1e-10
/* A normal is dependent on the active ones when ||J_2^T a|| <= QP_DEPENDENCE_TOL ||J^T a||. */
#define QP_DEPENDENCE_TOL 1e-10

typedef void (*qp_geqrf_fn)(int *m, int *n, double *a, int *lda, double *tau, double *work, int *lwork,
                            int *info);

/* lb <= v <= ub (n,), lo <= D v <= hi (p,); D row-major (p, n) (row j at d + j n); +-INFINITY
 * allowed in the bounds; lb, ub NULL: no box; p = 0: no rows (d, lo, hi unused). */
typedef struct {
    int n, p;
    const double *lb, *ub;
    const double *d, *lo, *hi;
} qp_constraints;

/* Output besides x: active[0 .. n_active-1], upper[...] and multipliers u[...] (length n each). */
typedef struct {
    int status, iterations, n_active;
} qp_info;

/* Workspace sizes (doubles, ints) of qp_solve_triangular; qp_solve_least_squares needs n
 * doubles more (qp_work_doubles(n, p) + n). Inline: a caller whose sizes are fixed at compile
 * time (the exported C) leaves them unused. */
static inline size_t qp_work_doubles(int n, int p) {
    return (size_t)2 * n * n + (size_t)6 * n + (size_t)2 * p;
}
static inline size_t qp_work_ints(int n, int p) { return (size_t)n + (size_t)p; }

/* ------------------------------------------------------------------------ the state of a solve */
/* The thin factor R^-T N = Q_a R_a of the active normals N (J_1 = R^-1 Q_a of Goldfarb and
 * Idnani, R^-1 applied by triangular solves, never formed). */
typedef struct {
    int n, p, q, iterations, ldr;
    const qp_constraints *con;
    const double *r; /* R (n x n upper triangular, column-major, leading dimension ldr) */
    double *qa;      /* Q_a (n x n, column-major, q columns used) */
    double *ra;      /* R_a (n x n, column-major, q x q used) */
    double *w;       /* R^-T a, then (I - Q_a Q_a^T) R^-T a for the normal a being added (n) */
    double *d1;      /* Q_a^T R^-T a (n) */
    double *z;       /* primal step R^-1 w (n) */
    double *dual;    /* dual step R_a^-1 d1 (n) */
    double *a;       /* the normal being added (n) */
    double *norms;   /* ||D_j|| (p) */
    double *dv;      /* D x (p) */
    int *flag;       /* 1 for an active constraint (n + p) */
    int *active, *upper;
    double *u, *x;
} qp_state;

/* Normal a (n, written to s->a) and bound b of constraint k on one side: a^T v >= b. */
static double qp_normal(const qp_state *s, int k, int up) {
    const int n = s->n;
    double *out = s->a;
    memset(out, 0, (size_t)n * sizeof(double));
    if (k < n) {
        out[k] = up ? -1.0 : 1.0;
        return up ? -s->con->ub[k] : s->con->lb[k];
    }
    const double *row = s->con->d + (size_t)(k - n) * n;
    for (int i = 0; i < n; i++) out[i] = up ? -row[i] : row[i];
    return up ? -s->con->hi[k - n] : s->con->lo[k - n];
}

/* The most violated constraint at x (normalised, as Constraints.most_violated): k, side in *up,
 * or -1 if none. Order of the search: box lower, box upper, rows lower, rows upper. */
static int qp_most_violated(qp_state *s, const double *x, int *up) {
    const qp_constraints *c = s->con;
    const int n = s->n, p = s->p;
    double worst = -QP_FEASIBILITY_TOL;
    int best = -1, side = 0;
    for (int pass = 0; pass < 2 && c->lb != NULL; pass++)
        for (int i = 0; i < n; i++) {
            const double b = pass ? c->ub[i] : c->lb[i];
            if (s->flag[i] || !isfinite(b)) continue;
            const double sc = (pass ? b - x[i] : x[i] - b) / (1.0 + fabs(b));
            if (sc < worst) worst = sc, best = i, side = pass;
        }
    for (int jr = 0; jr < p; jr++) {
        const double *row = c->d + (size_t)jr * n;
        double acc = 0.0;
        for (int i = 0; i < n; i++) acc += row[i] * x[i];
        s->dv[jr] = acc;
    }
    for (int pass = 0; pass < 2; pass++)
        for (int jr = 0; jr < p; jr++) {
            const double b = pass ? c->hi[jr] : c->lo[jr];
            if (s->flag[n + jr] || !isfinite(b)) continue;
            const double sc = (pass ? b - s->dv[jr] : s->dv[jr] - b) / s->norms[jr] / (1.0 + fabs(b / s->norms[jr]));
            if (sc < worst) worst = sc, best = n + jr, side = pass;
        }
    *up = side;
    return best;
}

/* y = R^-1 y in place: back substitution by columns. */
static void qp_solve_r(const qp_state *s, double *y) {
    for (int c = s->n - 1; c >= 0; c--) {
        const double *rc = s->r + (size_t)c * s->ldr;
        y[c] /= rc[c];
        const double yc = y[c];
        for (int i = 0; i < c; i++) y[i] -= yc * rc[i];
    }
}

/* For the normal s->a of constraint k: w = R^-T a (forward substitution from row first, the
 * first nonzero of a), d1 = Q_a^T w and w -= Q_a d1, twice (Gram-Schmidt with
 * reorthogonalisation). Returns whether a depends on the active normals (||w|| tiny). */
static int qp_project(qp_state *s, int k) {
    const int n = s->n, q = s->q, first = k < n ? k : 0;
    double *w = s->w, bb = 0.0;
    memset(w, 0, (size_t)first * sizeof(double));
    for (int i = first; i < n; i++) { /* R^T w = a: w_i = (a_i - sum_{j<i} R_ji w_j) / R_ii */
        const double *ri = s->r + (size_t)i * s->ldr;
        double acc = s->a[i];
        for (int j = first; j < i; j++) acc -= ri[j] * w[j];
        w[i] = acc / ri[i];
        bb += w[i] * w[i];
    }
    for (int c = 0; c < q; c++) s->d1[c] = 0.0;
    for (int pass = 0; pass < 2; pass++) {
        for (int c = 0; c < q; c++) { /* coefficients, then the subtraction (classical Gram-Schmidt) */
            const double *qc = s->qa + (size_t)c * n;
            double acc = 0.0;
            for (int i = 0; i < n; i++) acc += qc[i] * w[i];
            s->dual[c] = acc;
        }
        for (int c = 0; c < q; c++) {
            const double *qc = s->qa + (size_t)c * n, e = s->dual[c];
            for (int i = 0; i < n; i++) w[i] -= e * qc[i];
            s->d1[c] += e;
        }
    }
    double ww = 0.0;
    for (int i = 0; i < n; i++) ww += w[i] * w[i];
    return ww <= QP_DEPENDENCE_TOL * QP_DEPENDENCE_TOL * bb;
}

/* (c, s) with c a + s b = sqrt(a^2 + b^2), -s a + c b = 0. */
static double qp_givens(double a, double b, double *c, double *sn) {
    const double h = sqrt(a * a + b * b);
    if (h == 0.0) {
        *c = 1.0, *sn = 0.0;
    } else {
        *c = a / h, *sn = b / h;
    }
    return h;
}

/* Append the projected normal (s->d1, s->w): Q_a gains w / ||w||, R_a the column [d1; ||w||]. */
static void qp_add(qp_state *s, int k, int up, double u_new) {
    const int n = s->n, q = s->q;
    double ww = 0.0;
    for (int i = 0; i < n; i++) ww += s->w[i] * s->w[i];
    const double h = sqrt(ww);
    double *qc = s->qa + (size_t)q * n, *rc = s->ra + (size_t)q * n;
    for (int i = 0; i < n; i++) qc[i] = s->w[i] / h;
    memcpy(rc, s->d1, (size_t)q * sizeof(double));
    rc[q] = h;
    s->active[q] = k, s->upper[q] = up, s->u[q] = u_new;
    s->flag[k] = 1;
    s->q = q + 1;
    s->iterations++;
}

/* Remove the active constraint at position pos and restore R_a to triangular form by Givens
 * rotations of its rows, applied to the columns of Q_a. */
static void qp_drop(qp_state *s, int pos) {
    const int n = s->n, q = s->q;
    double *ra = s->ra;
    s->flag[s->active[pos]] = 0;
    for (int c = pos; c < q - 1; c++) {
        memcpy(ra + (size_t)c * n, ra + (size_t)(c + 1) * n, (size_t)q * sizeof(double));
        s->active[c] = s->active[c + 1], s->upper[c] = s->upper[c + 1], s->u[c] = s->u[c + 1];
    }
    for (int i = pos; i < q - 1; i++) { /* R_a is upper Hessenberg from column pos on */
        double c, sn;
        ra[(size_t)i * n + i] = qp_givens(ra[(size_t)i * n + i], ra[(size_t)i * n + i + 1], &c, &sn);
        ra[(size_t)i * n + i + 1] = 0.0;
        for (int col = i + 1; col < q - 1; col++) {
            double *e = ra + (size_t)col * n + i;
            const double t = c * e[0] + sn * e[1];
            e[1] = c * e[1] - sn * e[0];
            e[0] = t;
        }
        double *x = s->qa + (size_t)i * n, *y = x + n;
        for (int t = 0; t < n; t++) {
            const double v = c * x[t] + sn * y[t];
            y[t] = c * y[t] - sn * x[t];
            x[t] = v;
        }
    }
    s->q = q - 1;
    s->iterations++;
}

/* Back substitution R_a y = b (q x q, in place in y), column-oriented. */
static void qp_solve_ra(const qp_state *s, double *y) {
    const int n = s->n;
    for (int c = s->q - 1; c >= 0; c--) {
        const double *col = s->ra + (size_t)c * n;
        y[c] /= col[c];
        for (int i = 0; i < c; i++) y[i] -= y[c] * col[i];
    }
}

/* x = v0 + H^-1 N u = v0 + R^-1 Q_a R_a u: the minimiser on the active set. */
static void qp_minimiser(qp_state *s, const double *v0) {
    const int n = s->n, q = s->q;
    for (int c = 0; c < q; c++) { /* dual = R_a u */
        double acc = 0.0;
        for (int i = c; i < q; i++) acc += s->ra[(size_t)i * n + c] * s->u[i];
        s->dual[c] = acc;
    }
    memset(s->z, 0, (size_t)n * sizeof(double));
    for (int c = 0; c < q; c++) {
        const double *qc = s->qa + (size_t)c * n, e = s->dual[c];
        for (int i = 0; i < n; i++) s->z[i] += e * qc[i];
    }
    qp_solve_r(s, s->z);
    for (int i = 0; i < n; i++) s->x[i] = v0[i] + s->z[i];
}

/* Warm start: the constraints active[0 .. count-1] (sides in upper) as equalities, then drop
 * those with negative multipliers (all at once, highest position first, and again) and set x to
 * the minimiser on the rest. Entry i is read before position q <= i is written. */
static int qp_warm_start(qp_state *s, const double *v0, int count) {
    const int n = s->n;
    for (int i = 0; i < count; i++) {
        const int k = s->active[i], up = s->upper[i] != 0;
        if (k < 0 || k >= n + s->p || s->flag[k]) return QP_INVALID;
        const double b = qp_normal(s, k, up);
        if (qp_project(s, k) == 0 && isfinite(b)) qp_add(s, k, up, 0.0);
    }
    while (s->q > 0) {
        const int q = s->q;
        for (int i = 0; i < q; i++) { /* rhs = b - a^T v0 */
            const double b = qp_normal(s, s->active[i], s->upper[i]);
            double av = 0.0;
            for (int t = 0; t < n; t++) av += s->a[t] * v0[t];
            s->u[i] = b - av;
        }
        for (int c = 0; c < q; c++) { /* u = R_a^-1 R_a^-T rhs: forward, then back substitution */
            const double *col = s->ra + (size_t)c * n;
            double acc = s->u[c];
            for (int i = 0; i < c; i++) acc -= col[i] * s->u[i];
            s->u[c] = acc / col[c];
        }
        qp_solve_ra(s, s->u);
        int dropped = 0;
        for (int pos = q - 1; pos >= 0; pos--)
            if (s->u[pos] < 0.0) qp_drop(s, pos), dropped = 1;
        if (!dropped) break;
    }
    if (s->q > 0)
        qp_minimiser(s, v0);
    else
        memcpy(s->x, v0, (size_t)n * sizeof(double));
    return QP_OPTIMAL;
}

/* The dual iterations from a dual-feasible point (Goldfarb-Idnani step 2). */
static int qp_iterate(qp_state *s, int max_iter) {
    const int n = s->n;
    for (;;) {
        int up;
        const int k = qp_most_violated(s, s->x, &up);
        if (k < 0) return QP_OPTIMAL;
        double u_new = 0.0;
        for (;;) { /* until constraint k is added */
            if (s->iterations >= max_iter) return QP_ITERATION_LIMIT;
            const int q = s->q;
            const double b = qp_normal(s, k, up);
            const int dependent = qp_project(s, k);
            memcpy(s->dual, s->d1, (size_t)q * sizeof(double));
            qp_solve_ra(s, s->dual);
            /* Partial step: the largest t keeping u - t dual >= 0 (the active one to drop). */
            double t_dual = INFINITY;
            int pos = -1;
            for (int i = 0; i < q; i++)
                if (s->dual[i] > 0.0 && s->u[i] / s->dual[i] < t_dual) t_dual = s->u[i] / s->dual[i], pos = i;
            if (dependent) { /* no primal step possible: a dual step only */
                if (pos < 0) return QP_INFEASIBLE;
                for (int i = 0; i < q; i++) s->u[i] -= t_dual * s->dual[i];
                u_new += t_dual;
                qp_drop(s, pos);
                continue;
            }
            double ww = 0.0, ax = 0.0;
            for (int i = 0; i < n; i++) {
                s->z[i] = s->w[i];
                ww += s->w[i] * s->w[i];
                ax += s->a[i] * s->x[i];
            }
            qp_solve_r(s, s->z); /* z = R^-1 w: H z = a - N dual */
            const double t_full = -(ax - b) / ww; /* a^T z = ||w||^2: makes a^T x = b */
            const double t = t_full < t_dual ? t_full : t_dual;
            for (int i = 0; i < n; i++) s->x[i] += t * s->z[i];
            for (int i = 0; i < q; i++) s->u[i] -= t * s->dual[i];
            u_new += t;
            if (t_full <= t_dual) {
                qp_add(s, k, up, u_new);
                break;
            }
            qp_drop(s, pos);
        }
    }
}

/* min 1/2 ||R (v - v0)||^2 subject to con, R (n x n upper triangular, column-major, leading
 * dimension ldr) nonsingular, v0 the unconstrained minimiser; rows of D nonzero. Warm start:
 * info->n_active entries of active/upper on entry (0: cold). On exit x (n), active, upper,
 * u (multipliers, >= 0) of length info->n_active, info->iterations (constraints added and
 * dropped) and info->status (also returned). work, iwork: qp_work_doubles(n, p),
 * qp_work_ints(n, p). */
static int qp_solve_triangular(int n, const double *r, int ldr, const double *v0, const qp_constraints *con,
                               int max_iter, double *x, int *active, int *upper, double *u, qp_info *info,
                               double *work, int *iwork) {
    const int p = con->p;
    qp_state s = {.n = n, .p = p, .q = 0, .iterations = 0, .ldr = ldr, .con = con, .r = r, .active = active,
                  .upper = upper, .u = u, .x = x};
    s.qa = work, s.ra = s.qa + (size_t)n * n, s.w = s.ra + (size_t)n * n, s.d1 = s.w + n, s.z = s.d1 + n;
    s.dual = s.z + n, s.a = s.dual + n, s.norms = s.a + n, s.dv = s.norms + p;
    s.flag = iwork;
    const int warm = info->n_active;
    info->iterations = 0, info->n_active = 0;
    memset(s.flag, 0, (size_t)(n + p) * sizeof(int));
    for (int jr = 0; jr < p; jr++) {
        const double *row = con->d + (size_t)jr * n;
        double acc = 0.0;
        for (int i = 0; i < n; i++) acc += row[i] * row[i];
        s.norms[jr] = sqrt(acc);
    }
    int up, finite = 1;
    for (int i = 0; i < n; i++) finite &= isfinite(v0[i]) != 0;
    memcpy(x, v0, (size_t)n * sizeof(double));
    if (qp_most_violated(&s, v0, &up) < 0) /* the unconstrained minimiser is feasible */
        return info->status = finite ? QP_OPTIMAL : QP_SINGULAR;
    double dmin = INFINITY, dmax = 0.0;
    for (int i = 0; i < n; i++) {
        dmin = fmin(dmin, fabs(r[(size_t)i * ldr + i]));
        dmax = fmax(dmax, fabs(r[(size_t)i * ldr + i]));
    }
    if (!finite || !(dmin > n * DBL_EPSILON * dmax)) return info->status = QP_SINGULAR;
    int status = warm > 0 ? qp_warm_start(&s, v0, warm) : QP_OPTIMAL;
    if (status == QP_OPTIMAL) status = qp_iterate(&s, max_iter);
    info->iterations = s.iterations, info->n_active = s.q;
    for (int i = 0; i < n && status != QP_INVALID; i++)
        if (!isfinite(x[i])) status = QP_SINGULAR;
    for (int i = 0; i < s.q; i++)
        if (!isfinite(u[i])) status = QP_SINGULAR;
    return info->status = status;
}

/* The previous control step's active box bounds moved one step on (controllers.qp.
 * shifted_active_set): box constraint i becomes i - nu, those of the first step (i < nu) and
 * rows of D (i >= n) are dropped. In place; returns the new count. */
static int qp_shift_active(int *active, int *upper, int count, int nu, int n) {
    int kept = 0;
    for (int i = 0; i < count; i++)
        if (active[i] >= nu && active[i] < n) {
            active[kept] = active[i] - nu, upper[kept] = upper[i];
            kept++;
        }
    return kept;
}

/* LAPACK workspace (doubles) dgeqrf wants for an m x cols matrix (a workspace query; inline:
 * unused where there is no LAPACK). */
static inline int qp_geqrf_lwork(qp_geqrf_fn geqrf, int m, int cols) {
    double best = 0.0, dummy = 0.0;
    int query = -1, info = 0, lda = m > 1 ? m : 1;
    geqrf(&m, &cols, &dummy, &lda, &dummy, &best, &query, &info);
    return info == 0 && best >= 1.0 ? (int)best : cols;
}

/* min 1/2 ||S v - rhs||^2 subject to con from the triangular factor of [S | rhs]: aug (column-major,
 * leading dimension lda) holds R (n x n) and (Q^T rhs)[:n] in its first n rows, m the rows of S (the
 * rank test). The rest as qp_solve_triangular; status QP_SINGULAR without iterations if
 * min |R_ii| <= max(m, n) eps max |R_ii| (or the factorisation failed: factor_info != 0). */
static int qp_solve_factored(int m, int n, const double *aug, int lda, int factor_info, const qp_constraints *con,
                             int max_iter, double *x, int *active, int *upper, double *u, qp_info *info, double *work,
                             int *iwork) {
    double dmin = INFINITY, dmax = 0.0;
    for (int i = 0; i < n; i++) {
        dmin = fmin(dmin, fabs(aug[(size_t)i * lda + i]));
        dmax = fmax(dmax, fabs(aug[(size_t)i * lda + i]));
    }
    if (factor_info != 0 || !(dmin > (m > n ? m : n) * DBL_EPSILON * dmax)) {
        info->iterations = 0, info->n_active = 0;
        for (int i = 0; i < n; i++) x[i] = NAN;
        return info->status = QP_SINGULAR;
    }
    double *v0 = work; /* R v0 = (Q^T rhs)[:n], then the QP with the rest of the workspace */
    memcpy(v0, aug + (size_t)n * lda, (size_t)n * sizeof(double));
    for (int c = n - 1; c >= 0; c--) {
        const double *rc = aug + (size_t)c * lda;
        v0[c] /= rc[c];
        for (int i = 0; i < c; i++) v0[i] -= v0[c] * rc[i];
    }
    return qp_solve_triangular(n, aug, lda, v0, con, max_iter, x, active, upper, u, info, work + n, iwork);
}

/* Whether v (n,) lies in the box [lb, ub] within the QP's feasibility tolerance (then the
 * unbounded minimiser is the bounded one). */
static inline int qp_inside_box(int n, const double *lb, const double *ub, const double *v) {
    for (int i = 0; i < n; i++) {
        if (v[i] < lb[i] - QP_FEASIBILITY_TOL * (1.0 + fabs(lb[i]))) return 0;
        if (v[i] > ub[i] + QP_FEASIBILITY_TOL * (1.0 + fabs(ub[i]))) return 0;
    }
    return 1;
}

/* min 1/2 ||S v - rhs||^2 subject to con. aug (m x (n+1), column-major, leading dimension
 * lda >= m, m >= n): [S | rhs] on entry, its QR on exit: by geqrf with tau (n+1) and lapack_work
 * (lwork >= qp_geqrf_lwork(geqrf, m, n+1)), or, with geqrf NULL (tau, lapack_work unused), by
 * householder_qr. The rest as qp_solve_factored. */
static int qp_solve_least_squares(int m, int n, double *aug, int lda, const qp_constraints *con, int max_iter,
                                  qp_geqrf_fn geqrf, double *tau, double *lapack_work, int lwork, double *x,
                                  int *active, int *upper, double *u, qp_info *info, double *work, int *iwork) {
    int cols = n + 1, lapack_info = 0, mm = m, ld = lda;
    if (geqrf != NULL)
        geqrf(&mm, &cols, aug, &ld, tau, lapack_work, &lwork, &lapack_info);
    else
        householder_qr(m, cols, aug, lda);
    return qp_solve_factored(m, n, aug, lda, lapack_info, con, max_iter, x, active, upper, u, info, work, iwork);
}

#endif /* SLIDING_STAR_QP_H */
