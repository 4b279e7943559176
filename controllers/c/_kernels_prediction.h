/* The GPC's linearized model: the differences (7)-(9), its series, the prediction (10)-(12), (14), the delayed state.
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */
#include "_linearization.h"  /* velocity_matrix_2: a2 of (7)-(8), shared with the exported C */
#include "_gpc_prediction.h" /* the series, the ZOH model, the prediction, the stacked system: shared too */

/* The constants of the GPC's prediction and criterion (_gpc_prediction.h) as the object holds them. */
static gpc_problem GPC_problem(const GPCObject *self) {
    const gpc_problem g = {.ts = self->ts, .n = self->n, .n_o = self->n_o, .n_u = self->n_u, .nu = self->nu,
                           .incremental = self->incremental,
                           .held = self->n_u < self->n && self->tail == RIC_TAIL_HOLD,
                           .series_order = SERIES_ORDER, .series_radius = SERIES_RADIUS, .coef = self->coef,
                           .rows_g = self->rows_g, .cols = self->cols, .m = self->m, .qy = self->qy, .qu = self->qu,
                           .qy_is_common = !isnan(self->qy_common), .qy_common = self->qy_common,
                           .qu_min = self->qu_min, .qu_sq = self->qu_sq, .tol = self->tol};
    return g;
}

/* DelayCompensation.present_state: X(k) from the delayed state x (4 or 6,) and the inputs designed
 * since (past: rows oldest first, zeros before the first step), X(j+1) = A X(j) + B v(j),
 * eq. (10) or (14), with the packed state model (ap, bp). In place. */
static void present_state(const GPCObject *self, const double *ap, const double *bp, const double *past, int rows,
                          double *x) {
    const int nu = self->nu, nx = self->incremental ? 6 : 4;
    for (int r = 0; r < rows; r++) {
        const double *v = past + (size_t)r * nu;
        double xn[6];
        for (int i = 0; i < nx; i++) {
            double s = 0.0;
            for (int j = 0; j < nx; j++) s += ap[i * nx + j] * x[j];
            double t = 0.0;
            for (int c = 0; c < nu; c++) t += bp[i * nu + c] * v[c];
            xn[i] = s + t;
        }
        memcpy(x, xn, (size_t)nx * sizeof(double));
    }
}
