/* The GPC criterion (17)-(19): the square-root Riccati recursion (unbounded), the stacked system
 * (19) and the dual active-set QP on its factor (bounded).
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */

/* Whether the stacked system (19) certainly has full numerical rank, so that the reference
 * (controllers.gpc._solve_full_rank: min |R_ii| <= tol max |R_ii| falls back to minimum norm)
 * gives the least-squares minimiser the Riccati recursion computes. The Qu rows give
 * sigma_min >= min(qu) and max |R_ii| <= ||S||_F; ||S||_F^2 <= N (max qy)^2 sum_j (||H_j||^2 +
 * ||H_1 + ... + H_j||^2) + ||qu||^2 (every column of G M is a shifted copy of one of H's or of the
 * running sums' columns), with H_j = C A^(j-1) B of the packed model (ap, bp), eq. (12). */
static int rank_certain(const GPCObject *self, const double *ap, const double *bp) {
    const int nx = self->incremental ? 6 : 4, nu = self->nu, n = self->n;
    double p[6][3], pn[6][3], hs[2][3] = {{0.0}}, zz = 0.0, qmax = 0.0;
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
    for (int r = 0; r < self->rows_g; r++) qmax = fmax(qmax, self->qy[r]);
    return self->qu_min > self->tol * sqrt(n * qmax * qmax * zz + self->qu_sq);
}

/* The criterion (17)-(18) by the square-root Riccati recursion (_riccati.h) on the packed model
 * (ap, bp), C = [I 0], from the state x: the first `count` moves into v (count x nu); 0, or -1
 * (the stacked system may be rank deficient, or a value turned non-finite: the reference decides). */
static int criterion_riccati(GPCObject *self, const double *ap, const double *bp, const double *x, int count,
                             double *v) {
    static const double c6[12] = {1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0}, c4[8] = {1, 0, 0, 0, 0, 1, 0, 0};
    const ric_dims d = GPC_dims(self);
    if (!rank_certain(self, ap, bp)) return -1;
    const int rc = ric_solve(&d, ap, bp, self->incremental ? c6 : c4, x, self->wbuf, self->ric_qy, self->qu, count,
                             v, self->ric_work, NULL);
    return rc == RIC_OK ? 0 : -1;
}

/* The stacked system (19) [Qy G M | Qy (w - f); Qu | 0] into self->aug (column-major, m x (cols + 1)).
 * z holds H and H_sum by input column, as markov writes them (scaled here in place). */
static void stacked_system(GPCObject *self, const double *free, const double *w) {
    const int rg = self->rows_g, cols = self->cols, m = self->m;
    const int r0 = self->n_o * 2;
    const npy_intp zsize = 2 * (npy_intp)self->n * 2 * self->nu;
    double *z = self->z, *aug = self->aug;
    const double c = self->qy_common;
    const int common = !isnan(c);
    if (common && c != 1.0)
        for (npy_intp i = 0; i < zsize; i++) z[i] *= c; /* Qy G, eq. (19), one weight for every row */
    /* Qy G M (rows_g, cols), column by column, eq. (19): G is block lower-triangular Toeplitz in
     * the Markov parameters, block (i, l) = H_(i-l+1) (row i of the outputs k+i+1, column l of the
     * moves), and the last column, if N_u < N and the moves are held beyond N_u, holds the running
     * sums (eq. (17)), as gpc._stacked_system builds it. Column (l, c) is input c's column of H
     * shifted down by l blocks: zeros, then one copy. */
    const int n = self->n, nu = self->nu, n_u = self->n_u, n_o = self->n_o;
    const int held = n_u < n && self->tail == RIC_TAIL_HOLD;
    for (int col = 0; col < cols; col++) {
        const int l = col / nu, ci = col % nu;
        const double *src = z + ((l == n_u - 1 && held) ? (npy_intp)n * 2 * nu : 0) + (npy_intp)ci * 2 * n;
        double *dst = aug + (size_t)col * m;
        const int first = l > n_o ? l : n_o; /* first block row i >= n_o with i >= l */
        memset(dst, 0, (size_t)2 * (first - n_o) * sizeof(double));
        memcpy(dst + 2 * (first - n_o), src + 2 * (first - l), (size_t)2 * (n - first) * sizeof(double));
        if (!common)
            for (int r = 0; r < rg; r++) dst[r] *= self->qy[r];
        for (int r = 0; r < cols; r++) dst[rg + r] = 0.0; /* [Qu | 0] below, eq. (19) */
        dst[rg + col] = self->qu[col];
    }
    double *rhs = aug + (size_t)cols * m; /* Qy (w - f), eq. (19) */
    for (int r = 0; r < rg; r++)
        rhs[r] = common ? c * (w[r0 + r] - free[r0 + r]) : self->qy[r] * (w[r0 + r] - free[r0 + r]);
    for (int r = 0; r < cols; r++) rhs[rg + r] = 0.0;
}

/* Whether the moves v (cols,) lie in the box [lb, ub] (the QP's feasibility test, _qp.h). */
static int inside_box(const GPCObject *self, const double *v) {
    for (int i = 0; i < self->cols; i++) {
        if (v[i] < self->lb[i] - QP_FEASIBILITY_TOL * (1.0 + fabs(self->lb[i]))) return 0;
        if (v[i] > self->ub[i] + QP_FEASIBILITY_TOL * (1.0 + fabs(self->ub[i]))) return 0;
    }
    return 1;
}

/* The rows D, lo, hi of the general inequalities on V (self->dmat, dlo, dhi), as controllers.qp
 * builds them: the drive-force increments lo <= u(k+j) - u(k+j-1) <= hi (u(k-1) - u_g = du0,
 * qp.increment_constraints), then the predicted positions lo <= F x + G M V <= hi, eq. (12)
 * (qp.output_constraints; G M from z, before stacked_system scales it). */
static void inequality_rows(GPCObject *self, const double *free, const double du0[3]) {
    const int cols = self->cols, nu = self->nu, n = self->n, n_u = self->n_u;
    double *d = self->dmat;
    int r = 0;
    memset(d, 0, (size_t)self->p * cols * sizeof(double));
    if (self->inc_limit > 0.0)
        for (; r < cols; r++) {
            d[(size_t)r * cols + r] = 1.0;
            if (r >= nu) d[(size_t)r * cols + r - nu] = -1.0;
            self->dlo[r] = -self->inc_limit + (r < nu ? du0[r] : 0.0);
            self->dhi[r] = self->inc_limit + (r < nu ? du0[r] : 0.0);
        }
    if (!self->outputs) return;
    const int held = n_u < n && self->tail == RIC_TAIL_HOLD;
    for (int row = 0; row < 2 * n; row++, r++) { /* output row: step row / 2 + 1, component row % 2 */
        for (int col = 0; col < cols; col++) {
            const int l = col / nu, ci = col % nu, i = row / 2;
            const double *src = self->z + ((l == n_u - 1 && held) ? (npy_intp)n * 2 * nu : 0) + (npy_intp)ci * 2 * n;
            d[(size_t)r * cols + col] = i >= l ? src[row - 2 * l] : 0.0;
        }
        self->dlo[r] = self->out_lo[row % 2] - free[row];
        self->dhi[r] = self->out_hi[row % 2] - free[row];
    }
}

/* The constrained criterion: (17)-(19) with lb <= V <= ub (self->lb, self->ub, if bounded) and the
 * rows of inequality_rows on the stacked system, by the dual active-set QP of _qp.h on its QR,
 * warm-started from the previous step's active box bounds moved one step on. The moves V into
 * v (cols,); 0, or -1 (no optimum: the reference decides). */
static int criterion_bounded(GPCObject *self, const double *free, const double *w, const double du0[3], double *v) {
    if (self->p > 0) inequality_rows(self, free, du0);
    stacked_system(self, free, w);
    const qp_constraints con = {.n = self->cols, .p = self->p, .lb = self->bounded ? self->lb : NULL,
                                .ub = self->bounded ? self->ub : NULL, .d = self->dmat, .lo = self->dlo,
                                .hi = self->dhi};
    qp_info info = {.n_active = qp_shift_active(self->active, self->upper, self->n_active, self->nu, self->cols)};
    const int status = qp_solve_least_squares(self->m, self->cols, self->aug, self->m, &con,
                                              10 * (self->cols + self->p) + 10, dgeqrf_, self->tau, self->work,
                                              self->lwork,
                                              self->qp_x, self->active, self->upper, self->qp_mult, &info,
                                              self->qp_work, self->qp_iwork);
    self->n_active = status == QP_OPTIMAL ? info.n_active : 0;
    if (status != QP_OPTIMAL) return -1;
    memcpy(v, self->qp_x, (size_t)self->cols * sizeof(double));
    return 0;
}
