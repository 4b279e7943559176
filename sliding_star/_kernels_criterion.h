/* The GPC criterion (17)-(19).
 * Part of sliding_star._kernels: included once by _kernels.c, after the parts before it. */
/* The criterion (17)-(19) on the stacked system: the first moves V (N_u nu,) of (17)-(19) into v; 0, or -1 if the
 * stacked system may be rank deficient (the Python criterion then decides). z holds H and H_sum
 * by input column, as markov writes them. */
static int criterion(GPCObject *self, const double *free, const double *w, double *v) {
    const int rg = self->rows_g, cols = self->cols, m = self->m;
    const int r0 = self->n_o * 2;
    const npy_intp zsize = 2 * (npy_intp)self->n * 2 * self->nu;
    double *z = self->z, *aug = self->aug;
    const double c = self->qy_common;
    const int common = !isnan(c);
    if (common && c != 1.0)
        for (npy_intp i = 0; i < zsize; i++) z[i] *= c; /* Qy G, eq. (19), one weight for every row */
    /* Qy G M (rows_g, cols), column by column into the F-ordered buffer, eq. (19): G is block
     * lower-triangular Toeplitz in the Markov parameters, block (i, l) = H_(i-l+1) (row i of the
     * outputs k+i+1, column l of the moves), and the last column, if N_u < N, holds the running
     * sums (the inputs held beyond N_u, eq. (17)), as gpc._stacked_system builds it.
     * Column (l, c) is input c's column of H shifted down by l blocks: zeros, then one copy. */
    const int n = self->n, nu = self->nu, n_u = self->n_u, n_o = self->n_o;
    for (int col = 0; col < cols; col++) {
        const int l = col / nu, c = col % nu;
        const double *src = z + ((l == n_u - 1 && n_u < n) ? (npy_intp)n * 2 * nu : 0) + (npy_intp)c * 2 * n;
        double *dst = aug + (size_t)col * m;
        const int first = l > n_o ? l : n_o; /* first block row i >= n_o with i >= l */
        memset(dst, 0, (size_t)2 * (first - n_o) * sizeof(double));
        memcpy(dst + 2 * (first - n_o), src + 2 * (first - l), (size_t)2 * (n - first) * sizeof(double));
        if (!common)
            for (int r = 0; r < rg; r++) dst[r] *= self->qy[r];
        /* [Qu | 0] below, eq. (19). */
        for (int r = 0; r < cols; r++) dst[rg + r] = 0.0;
        dst[rg + col] = self->qu[col];
    }
    double *rhs = aug + (size_t)cols * m; /* Qy (w - f), eq. (19) */
    for (int r = 0; r < rg; r++) rhs[r] = common ? (w[r0 + r] - free[r0 + r]) : self->qy[r] * (w[r0 + r] - free[r0 + r]);
    if (common && c != 1.0)
        for (int r = 0; r < rg; r++) rhs[r] *= c;
    for (int r = 0; r < cols; r++) rhs[rg + r] = 0.0;
    int ncol = cols + 1, info = 0, lwork = self->lwork, mm = m;
    dgeqrf_(&mm, &ncol, aug, &mm, self->tau, self->work, &lwork, &info);
    /* Rank check of gpc._solve_full_rank (min |R_ii| <= tol max |R_ii| declines). As the Qu rows give
     * sigma_min >= min(qu) and max |R_ii| <= ||A||_F, it cannot fire while min(qu) > tol ||A||_F
     * (bounded from the gathered values): skipped then. */
    int certain = 0;
    if (common) {
        double zz = 0.0;
        for (npy_intp i = 0; i < zsize; i++) zz += z[i] * z[i];
        certain = self->qu_min > self->tol * sqrt(self->n * zz + self->qu_sq);
    }
    if (info != 0 || !certain) {
        double dmin = INFINITY, dmax = 0.0;
        for (int i = 0; i < cols; i++) {
            const double a = fabs(aug[(size_t)i * m + i]);
            dmin = fmin(dmin, a);
            dmax = fmax(dmax, a);
        }
        if (info != 0 || !(dmin > self->tol * dmax)) return -1;
    }
    /* R V = (Q^T r)[:cols], one triangular solve: back substitution by columns, the order of
     * operations of BLAS dtrsv (upper, no transpose), which LAPACK dtrtrs calls. */
    memcpy(v, rhs, (size_t)cols * sizeof(double));
    for (int j = cols - 1; j >= 0; j--) {
        const double *rj = aug + (size_t)j * m;
        v[j] /= rj[j];
        const double vj = v[j];
        for (int i = 0; i < j; i++) v[i] -= vj * rj[i];
    }
    return 0;
}

