/* The GPC criterion (17)-(19): the square-root Riccati recursion (unbounded), the stacked system
 * (19) and the dual active-set QP on its factor (bounded).
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */

/* The criterion (17)-(18) by the square-root Riccati recursion (_riccati.h) on the packed model
 * (ap, bp), C = [I 0], from the state x: the first `count` moves into v (count x nu); 0, or -1
 * (the stacked system may be rank deficient, or a value turned non-finite: the reference decides). */
static int criterion_riccati(GPCObject *self, const double *ap, const double *bp, const double *x, int count,
                             double *v) {
    static const double c6[12] = {1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0}, c4[8] = {1, 0, 0, 0, 0, 1, 0, 0};
    const ric_dims d = GPC_dims(self);
    const gpc_problem g = GPC_problem(self);
    if (!gpc_rank_certain(&g, ap, bp)) return -1; /* _gpc_prediction.h */
    const int rc = ric_solve(&d, ap, bp, self->incremental ? c6 : c4, x, self->wbuf, self->ric_qy, self->qu, count,
                             v, self->ric_work, NULL);
    return rc == RIC_OK ? 0 : -1;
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
    const gpc_problem g = GPC_problem(self);
    gpc_stacked_system(&g, self->z, free, w, self->aug); /* eq. (19), _gpc_prediction.h */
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
