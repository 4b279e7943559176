/*
 * Criterion (17)-(19) by a square-root (QR-based) Riccati recursion, plain C99, no allocation.
 * On the model (10) (or (14))
 *
 *   J = sum_{j=N_o+1}^{N} ||qy_j * (C x_j - w_j)||^2 + sum_{j=1}^{N_u} ||qu_j * u_{j-1}||^2,
 *   x_{j+1} = A x_j + B u_j,  x_0 = X(k),  u_j = u_{N_u-1} (hold) or 0 (zero) for j >= N_u,
 *
 * the cost-to-go from stage j is ||R_j z_j - r_j||^2 with R_j upper triangular; one stage is the
 * orthogonal-triangular decomposition of [R_{j+1} B, R_{j+1} A, r_{j+1}; diag(qu_j), 0, 0;
 * 0, qy_j C, qy_j w_j]. Its first nu rows give u_j = R_uu^{-1} (r_u - R_ux x_j); a forward pass
 * from x_0 recovers the moves. O(N (nx+nu)^3) operations.
 *
 * Arrays are row-major: a (nx, nx), b (nx, nu), c (ny, nx), x0 (nx,), w (N, ny) = w(k+1) ...
 * w(k+N), qy (N, ny) (>= 0), qu (N_u, nu) (> 0), u (moves, nu) with 1 <= moves <= N.
 */
#ifndef SSC_RICCATI_H
#define SSC_RICCATI_H

#include <stddef.h>

enum { RIC_TAIL_HOLD = 0, RIC_TAIL_ZERO = 1 };
enum { RIC_OK = 0, RIC_BAD_DIMS = -1, RIC_NONFINITE = -3 };

/* Sizes and horizons of one criterion (17). */
typedef struct {
    int nx, nu, ny;  /* states, inputs, outputs, each >= 1 */
    int n, n_o, n_u; /* N >= 1, 0 <= N_o <= N-1, 1 <= N_u <= N */
    int tail;        /* moves beyond N_u: RIC_TAIL_HOLD (u_j = u_{N_u-1}) or RIC_TAIL_ZERO */
} ric_dims;

/* Doubles of workspace ssc_ric_solve needs for these dims. */
size_t ssc_ric_workspace_size(const ric_dims *d);

/* The optimal moves u_0 ... u_{moves-1} of criterion (17) into u; work holds
 * ssc_ric_workspace_size(d) doubles. RIC_OK, RIC_BAD_DIMS or RIC_NONFINITE. */
int ssc_ric_solve(const ric_dims *d, const double *a, const double *b, const double *c, const double *x0,
                  const double *w, const double *qy, const double *qu, int moves, double *u, double *work);

#endif /* SSC_RICCATI_H */
