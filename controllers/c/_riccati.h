/*
 * Criterion (17)-(19) by a square-root (QR-based) Riccati recursion: header-only C, double
 * precision, no Python API, no allocation. The transcription of controllers/riccati.py
 * (solve_criterion_riccati), which documents the algorithm; in short, on the model (10)
 *
 *   J = sum_{j=N_o+1}^{N} ||qy_j * (C x_j - w_j)||^2 + sum_{j=1}^{N_u} ||qu_j * u_{j-1}||^2,
 *   x_{j+1} = A x_j + B u_j,  x_0 = X(k),  u_j = u_{N_u-1} (hold) or 0 (zero) for j >= N_u,
 *
 * the cost-to-go from stage j is ||R_j z_j - r_j||^2 with R_j upper triangular (z_j = x_j, or
 * [x_j; v] with the held input v for j >= N_u), and one stage is the orthogonal-triangular
 * decomposition of [R_{j+1} B, R_{j+1} A, r_{j+1}; diag(qu_j), 0, 0; 0, qy_j C, qy_j w_j]. Its first
 * nu rows give u_j = R_uu^{-1} (r_u - R_ux x_j); a forward pass from x_0 recovers the moves.
 * O(N (nx+nu)^3) operations against O((N nu)^3) for the stacked QR of (19).
 *
 * Use:
 *   ric_dims d = {nx, nu, ny, n, n_o, n_u, RIC_TAIL_HOLD};
 *   if (ric_check_dims(&d) != 0) ...;                  // horizons and sizes in range
 *   double *work = ... ric_workspace_size(&d) doubles, allocated once ...;
 *   int rc = ric_solve(&d, a, b, c, x0, w, qy, qu, moves, u, work, NULL);   // 0 on success
 *
 * Arrays are C-ordered (row-major, as numpy's default): a (nx, nx), b (nx, nu), c (ny, nx),
 * x0 (nx,), w (N, ny) = w(k+1) ... w(k+N), qy (N, ny) (>= 0), qu (N_u, nu) (> 0: the caller
 * checks; the recursion needs it), u (moves, nu) with 1 <= moves <= N (moves = 1: u(k) alone).
 *
 * Stage factorisations: each stage matrix is small ((nx+2nu+ny) x (nx+nu+1) at most, 10 x 9 for
 * the incremental robot model), where LAPACK's per-call overhead dominates (dgeqrf takes about
 * 1.1 us on 10 x 9, the plain Householder loop about 0.35 us). So with geqrf == NULL the
 * stages use householder_qr (_householder.h: the algorithm of LAPACK dgeqr2, reflectors
 * H = I - tau v v^T with v(0) = 1, beta = -sign(alpha) ||x||); a caller may pass LAPACK's
 * dgeqrf instead (as scipy.linalg.cython_lapack exports it), e.g. to cross-check: both give the
 * same moves to rounding. No scaling against overflow in the norms: a model whose cost-to-go
 * overflows (entries beyond 1e150) ends in RIC_NONFINITE, never in silent NaN.
 *
 * Plain C99 and libm only (the LAPACK routine is an optional function pointer): sliding-star
 * export-c copies this file into the exported C (ssc_riccati.h) and calls ric_solve with geqrf NULL.
 */
#ifndef SLIDING_STAR_RICCATI_H
#define SLIDING_STAR_RICCATI_H

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "_householder.h"

/* LAPACK dgeqrf, Fortran calling convention (32-bit integers, as scipy.linalg.cython_lapack). */
typedef void (*ric_geqrf_t)(int *m, int *n, double *a, int *lda, double *tau, double *work, int *lwork, int *info);

enum { RIC_TAIL_HOLD = 0, RIC_TAIL_ZERO = 1 };
enum { RIC_OK = 0, RIC_BAD_DIMS = -1, RIC_LAPACK = -2, RIC_NONFINITE = -3 };

/* Sizes and horizons of one criterion (17). */
typedef struct {
    int nx, nu, ny; /* states, inputs, outputs, each >= 1 */
    int n, n_o, n_u; /* N >= 1, 0 <= N_o <= N-1, 1 <= N_u <= N */
    int tail;        /* moves beyond N_u: RIC_TAIL_HOLD (u_j = u_{N_u-1}) or RIC_TAIL_ZERO */
} ric_dims;

/* Block sizes derived from the dims: state width of the tail stages, stage matrix bounds. */
typedef struct {
    int held;   /* the tail stages carry the held input (hold and N_u < N) */
    int nz;     /* width of the tail cost-to-go: nx + nu if held, else nx */
    int mmax;   /* most rows of a stage matrix */
    int ncol;   /* columns of a move stage: nu + nx + 1 (>= nz + 1) */
    int lwork;  /* LAPACK workspace (doubles) */
    size_t off_t, off_tau, off_lw, off_f, off_x, total; /* workspace layout (doubles) */
} ric_layout;

static ric_layout ric_layout_of(const ric_dims *d) {
    ric_layout l;
    l.held = d->tail == RIC_TAIL_HOLD && d->n_u < d->n;
    l.nz = d->nx + (l.held ? d->nu : 0);
    l.mmax = l.nz + d->nu + d->ny;
    l.ncol = d->nu + d->nx + 1;
    l.lwork = 64 * l.ncol; /* n * nb with LAPACK's block size nb <= 64 */
    l.off_t = (size_t)l.mmax * l.ncol;                               /* after the stage matrix M */
    l.off_tau = l.off_t + (size_t)l.nz * (l.nz + 1);                 /* after T = [R | r] */
    l.off_lw = l.off_tau + (size_t)l.ncol;                           /* after tau */
    l.off_f = l.off_lw + (size_t)l.lwork;                            /* stage factors */
    l.off_x = l.off_f + (size_t)d->n_u * d->nu * l.ncol;             /* forward-pass states */
    l.total = l.off_x + 2 * (size_t)d->nx;
    return l;
}

/* RIC_OK if the sizes and horizons are in range, else RIC_BAD_DIMS. */
static int ric_check_dims(const ric_dims *d) {
    if (d->nx < 1 || d->nu < 1 || d->ny < 1 || d->n < 1) return RIC_BAD_DIMS;
    if (d->n_o < 0 || d->n_o > d->n - 1 || d->n_u < 1 || d->n_u > d->n) return RIC_BAD_DIMS;
    if (d->tail != RIC_TAIL_HOLD && d->tail != RIC_TAIL_ZERO) return RIC_BAD_DIMS;
    return RIC_OK;
}

/* Doubles of workspace ric_solve needs for these dims (independent of `moves`); inline: a caller
 * whose sizes are fixed at compile time (the exported C) leaves it unused. */
static inline size_t ric_workspace_size(const ric_dims *d) { return ric_layout_of(d).total; }

/* Orthogonal-triangular decomposition of one stage matrix, by LAPACK if given. */
static int ric_qr(int m, int n, double *a, int lda, double *work, const ric_layout *l, ric_geqrf_t geqrf) {
    if (geqrf == NULL) {
        householder_qr(m, n, a, lda);
        return RIC_OK;
    }
    int mm = m, nn = n, ld = lda, lwork = l->lwork, info = 0;
    geqrf(&mm, &nn, a, &ld, work + l->off_tau, work + l->off_lw, &lwork, &info);
    return info == 0 ? RIC_OK : RIC_LAPACK;
}

/* Rows [0, qy_j C, qy_j w_j] of output step j (1-based) into the stage matrix at row r0: the
 * state columns start at column cx, the target is column ct, eq. (17). */
static void ric_output_rows(const ric_dims *d, const double *c, const double *w, const double *qy, int j,
                            double *m, int ld, int r0, int cx, int ct) {
    const int ny = d->ny, nx = d->nx;
    for (int r = 0; r < ny; r++) {
        const double q = qy[(size_t)(j - 1) * ny + r];
        for (int k = 0; k < nx; k++) m[(size_t)(cx + k) * ld + r0 + r] = q * c[(size_t)r * nx + k];
        m[(size_t)ct * ld + r0 + r] = q * w[(size_t)(j - 1) * ny + r];
    }
}

/* Rows 0 ... rows-1 of the cost-to-go T = [R | r] (column-major, leading dimension ld_t, R upper
 * triangular on nzt columns of which the first nx are the state) seen one stage earlier:
 * [R_x A] at column cx, [R_x B + R_v] at column cu (if cu >= 0; R_v = the held-input columns,
 * when nzt > nx), r at column ct of the stage matrix m (leading dimension ld). */
static void ric_propagate(const ric_dims *d, const double *t, int ld_t, int nzt, const double *a,
                          const double *b, double *m, int ld, int cx, int cu, int ct) {
    const int nx = d->nx, nu = d->nu;
    for (int col = 0; col < nx; col++) { /* R_x A: R_x upper triangular, row i from column i */
        double *dst = m + (size_t)(cx + col) * ld;
        for (int i = 0; i < nzt; i++) {
            double s = 0.0;
            for (int k = i; k < nx; k++) s += t[(size_t)k * ld_t + i] * a[(size_t)k * nx + col];
            dst[i] = s;
        }
    }
    if (cu >= 0) {
        for (int col = 0; col < nu; col++) { /* R_x B (+ R_v) */
            double *dst = m + (size_t)(cu + col) * ld;
            for (int i = 0; i < nzt; i++) {
                double s = nzt > nx ? t[(size_t)(nx + col) * ld_t + i] : 0.0;
                for (int k = i; k < nx; k++) s += t[(size_t)k * ld_t + i] * b[(size_t)k * nu + col];
                dst[i] = s;
            }
        }
    }
    memcpy(m + (size_t)ct * ld, t + (size_t)nzt * ld_t, (size_t)nzt * sizeof(double));
}

/* T (nzt x (nzt+1), column-major, leading dimension ld_t) = the upper triangle of rows
 * r0 ... r0+nzt-1, columns c0 ... c0+nzt of the factorised m, of which the first `avail` rows
 * exist (a stage with fewer rows than columns); the rest of T is zero. */
static void ric_take_triangle(const double *m, int ld, int r0, int c0, int avail, int nzt, double *t, int ld_t) {
    for (int col = 0; col <= nzt; col++) {
        int top = col < nzt ? col + 1 : nzt; /* the target column is full */
        if (top > avail) top = avail;
        const double *src = m + (size_t)(c0 + col) * ld + r0;
        double *dst = t + (size_t)col * ld_t;
        memcpy(dst, src, (size_t)top * sizeof(double));
        for (int i = top; i < nzt; i++) dst[i] = 0.0;
    }
}

/* Backward pass: the stage factors F_j = [R_uu R_ux r_u] (nu x ncol, column-major) of the moves
 * j = 0 ... N_u-1 into work + off_f. */
static int ric_backward(const ric_dims *d, const ric_layout *l, const double *a, const double *b, const double *c,
                        const double *w, const double *qy, const double *qu, double *work, ric_geqrf_t geqrf) {
    const int nx = d->nx, nu = d->nu, ny = d->ny, n = d->n, n_o = d->n_o, n_u = d->n_u;
    const int ld = l->mmax, ld_t = l->nz;
    double *m = work, *t = work + l->off_t;
    int nzt = l->nz, rc;
    /* Stage N: the last output alone (N > N_o), T from the QR of [qy_N C, 0, qy_N w_N]. */
    memset(m, 0, (size_t)ld * (nzt + 1) * sizeof(double));
    ric_output_rows(d, c, w, qy, n, m, ld, 0, 0, nzt);
    if ((rc = ric_qr(ny, nzt + 1, m, ld, work, l, geqrf)) != RIC_OK) return rc;
    ric_take_triangle(m, ld, 0, 0, ny, nzt, t, ld_t); /* ny < nzt: the remaining rows of T are zero */
    /* Tail stages j = N-1 ... N_u: u_j = v (held) or 0, [R_x A, R_x B + R_v, r] (+ output j). */
    for (int j = n - 1; j >= n_u; j--) {
        ric_propagate(d, t, ld_t, nzt, a, b, m, ld, 0, l->held ? nx : -1, nzt);
        int rows = nzt;
        if (j > n_o) {
            for (int col = nx; col < nzt; col++) memset(m + (size_t)col * ld + rows, 0, (size_t)ny * sizeof(double));
            ric_output_rows(d, c, w, qy, j, m, ld, rows, 0, nzt);
            rows += ny;
        }
        if ((rc = ric_qr(rows, nzt + 1, m, ld, work, l, geqrf)) != RIC_OK) return rc;
        ric_take_triangle(m, ld, 0, 0, rows, nzt, t, ld_t);
    }
    /* Move stages j = N_u-1 ... 0: [R B (+ R_v), R A, r; diag(qu_j), 0, 0; 0, qy_j C, qy_j w_j]. */
    const int ncol = l->ncol;
    for (int j = n_u - 1; j >= 0; j--) {
        ric_propagate(d, t, ld_t, nzt, a, b, m, ld, nu, 0, nu + nx);
        int rows = nzt;
        for (int col = 0; col < ncol; col++) memset(m + (size_t)col * ld + rows, 0, (size_t)nu * sizeof(double));
        for (int i = 0; i < nu; i++) m[(size_t)i * ld + rows + i] = qu[(size_t)j * nu + i]; /* eq. (17) */
        rows += nu;
        if (j >= 1 && j > n_o) { /* x_0 is given: no output row at j = 0 */
            for (int col = 0; col < nu; col++) memset(m + (size_t)col * ld + rows, 0, (size_t)ny * sizeof(double));
            ric_output_rows(d, c, w, qy, j, m, ld, rows, nu, nu + nx);
            rows += ny;
        }
        if ((rc = ric_qr(rows, ncol, m, ld, work, l, geqrf)) != RIC_OK) return rc;
        double *f = work + l->off_f + (size_t)j * nu * ncol; /* first nu rows: [R_uu R_ux r_u] */
        for (int col = 0; col < ncol; col++)
            for (int i = 0; i < nu; i++) f[(size_t)col * nu + i] = i <= col ? m[(size_t)col * ld + i] : 0.0;
        nzt = nx; /* from here on the cost-to-go is on x_j alone */
        ric_take_triangle(m, ld, nu, nu, nx, nx, t, ld_t);
    }
    return RIC_OK;
}

/* The optimal moves u_0 ... u_{moves-1} (moves x nu, row-major) of criterion (17); work holds
 * ric_workspace_size(d) doubles, geqrf is NULL (built-in Householder) or LAPACK dgeqrf.
 * Returns RIC_OK, RIC_BAD_DIMS (dims or moves out of range), RIC_LAPACK (dgeqrf info != 0) or
 * RIC_NONFINITE (a move is NaN or infinite: the recursion overflowed). */
static int ric_solve(const ric_dims *d, const double *a, const double *b, const double *c, const double *x0,
                     const double *w, const double *qy, const double *qu, int moves, double *u, double *work,
                     ric_geqrf_t geqrf) {
    if (ric_check_dims(d) != RIC_OK || moves < 1 || moves > d->n) return RIC_BAD_DIMS;
    const ric_layout l = ric_layout_of(d);
    int rc = ric_backward(d, &l, a, b, c, w, qy, qu, work, geqrf);
    if (rc != RIC_OK) return rc;
    const int nx = d->nx, nu = d->nu, ncol = l.ncol;
    double *x = work + l.off_x, *xn = x + nx;
    memcpy(x, x0, (size_t)nx * sizeof(double));
    const int free_moves = moves < d->n_u ? moves : d->n_u;
    for (int j = 0; j < free_moves; j++) {
        const double *f = work + l.off_f + (size_t)j * nu * ncol;
        double *uj = u + (size_t)j * nu;
        for (int i = 0; i < nu; i++) { /* r_u - R_ux x_j */
            double s = f[(size_t)(nu + nx) * nu + i];
            for (int k = 0; k < nx; k++) s -= f[(size_t)(nu + k) * nu + i] * x[k];
            uj[i] = s;
        }
        for (int i = nu - 1; i >= 0; i--) { /* R_uu u_j = ..., back substitution (|R_ii| >= min qu) */
            double s = uj[i];
            for (int k = i + 1; k < nu; k++) s -= f[(size_t)k * nu + i] * uj[k];
            uj[i] = s / f[(size_t)i * nu + i];
        }
        if (j + 1 < free_moves) { /* x_{j+1} = A x_j + B u_j, eq. (10) */
            for (int i = 0; i < nx; i++) {
                double s = 0.0;
                for (int k = 0; k < nx; k++) s += a[(size_t)i * nx + k] * x[k];
                for (int k = 0; k < nu; k++) s += b[(size_t)i * nu + k] * uj[k];
                xn[i] = s;
            }
            memcpy(x, xn, (size_t)nx * sizeof(double));
        }
    }
    for (int j = free_moves; j < moves; j++) /* beyond N_u: held or zero */
        for (int i = 0; i < nu; i++)
            u[(size_t)j * nu + i] = d->tail == RIC_TAIL_HOLD ? u[(size_t)(d->n_u - 1) * nu + i] : 0.0;
    for (int i = 0; i < moves * nu; i++)
        if (!isfinite(u[i])) return RIC_NONFINITE;
    return RIC_OK;
}

#endif /* SLIDING_STAR_RICCATI_H */
