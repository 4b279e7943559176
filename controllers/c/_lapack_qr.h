/* LAPACK's dgeqrf, the one SciPy ships (taken at import: the module's only static state).
 * Part of sliding_star.controllers._kernels: included once by _kernels.c. */
/* ------------------------------------------------------------------------------- LAPACK */
typedef void (*geqrf_t)(int *m, int *n, double *a, int *lda, double *tau, double *work, int *lwork, int *info);
static geqrf_t dgeqrf_ = NULL;

static int load_lapack(void) {
    dgeqrf_ = (geqrf_t)scipy_lapack_function("dgeqrf");
    return dgeqrf_ != NULL ? 0 : -1;
}

