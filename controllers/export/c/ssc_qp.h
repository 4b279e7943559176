/*
 * The dual active-set QP of the bounded GPC (Goldfarb-Idnani on the factor R), plain C99:
 *
 *     min_v 1/2 ||S v - r||^2  subject to  lb <= v <= ub,  lo <= D v <= hi
 *
 * with S (m x n, m >= n) of full column rank: the stacked system of the criterion (19) with
 * bounds on the drive forces. No allocation: the caller provides the workspace. Constraint k in
 * 0 ... n-1 is the box on v_k, k in n ... n+p-1 row k-n of D; an active constraint sits at its
 * lower side (upper[i] = 0) or its upper side (upper[i] = 1).
 */
#ifndef SSC_QP_H
#define SSC_QP_H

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

/* Workspace sizes (doubles, ints) of the QP on the factor; ssc_qp_solve_least_squares needs n
 * doubles more (SSC_QP_WORK_DOUBLES(n, p) + n). */
#define SSC_QP_WORK_DOUBLES(n, p) (2 * (n) * (n) + 6 * (n) + 2 * (p))
#define SSC_QP_WORK_INTS(n, p) ((n) + (p))

/* min 1/2 ||S v - rhs||^2 subject to con; aug = [S | rhs] (m x (n+1), column-major), factorised
 * in place. Warm start: info->n_active entries of active/upper on entry (0: cold). Returns the status. */
int ssc_qp_solve_least_squares(int m, int n, double *aug, int lda, const qp_constraints *con, int max_iter,
                               double *x, int *active, int *upper, double *u, qp_info *info, double *work,
                               int *iwork);
/* The previous step's active box bounds moved one step on (box constraint i becomes i - nu; those
 * of the first step and rows of D are dropped). In place; returns the new count. */
int ssc_qp_shift_active(int *active, int *upper, int count, int nu, int n);

#endif /* SSC_QP_H */
