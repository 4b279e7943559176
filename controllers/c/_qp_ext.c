/*
 * sliding_star.controllers._qp: the C dual active-set QP of _qp.h, the solver behind the public
 * bounded solves of controllers.qp and gpc.solve_criterion_bounded (backend "auto").
 *
 *   solve_least_squares(a, b, lb, ub, d=None, lo=None, hi=None, active=None, upper=None, max_iter=-1)
 *   solve_triangular(r, v0, lb, ub, d=None, lo=None, hi=None, active=None, upper=None, max_iter=-1)
 *       -> (x (n,), active (q,) int64, upper (q,) bool, multipliers (q,), iterations, status)
 *   lstsq(a, b) -> x (n,): the unbounded solve (dgeqrf of [a | b], back substitution), the
 *       baseline a bounded solve with no active bound is measured against.
 *   shift_active(active, upper, nu, n) -> (active, upper): qp_shift_active (warm starts).
 *   criterion_bounded(f, g, x, w, qy, qu, n, ny, nu, n_o, n_u, hold, lb, ub, max_iter) -> (v, iterations,
 *       status): gpc.solve_criterion_bounded on the compiled QP, the stacked system (19) formed and
 *       factored here (its Qu block taken as the triangle it is, LAPACK's dtpqrt).
 *
 * The arguments and results are those of controllers.qp.solve_least_squares_qp /
 * solve_triangular_qp (status: 0 optimal, 1 infeasible, 2 iteration limit, 3 singular); a warm
 * start is the (active, upper) of a previous result. lb, ub may be None (no box). Workspace is
 * allocated per call here; the header itself never allocates. LAPACK's dgeqrf is SciPy's, taken
 * from scipy.linalg.cython_lapack at import (the module's only static state).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include "_qp.h"
#include "_scipy_lapack.h"

static qp_geqrf_fn qp_dgeqrf = NULL;
/* LAPACK dtpqrt: the QR of [A; B], A upper triangular (the Qu block of (19) is diagonal). */
typedef void (*tpqrt_fn)(int *m, int *n, int *l, int *nb, double *a, int *lda, double *b, int *ldb, double *t,
                         int *ldt, double *work, int *info);
static tpqrt_fn qp_dtpqrt = NULL;

static int load_dgeqrf(void) {
    qp_dgeqrf = (qp_geqrf_fn)scipy_lapack_function("dgeqrf");
    qp_dtpqrt = qp_dgeqrf != NULL ? (tpqrt_fn)scipy_lapack_function("dtpqrt") : NULL;
    return qp_dtpqrt != NULL ? 0 : -1;
}

/* A C-contiguous float64 array of ndim dimensions (new reference), or NULL with an error. */
static PyArrayObject *as_array(PyObject *obj, int ndim, const char *name) {
    PyArrayObject *arr = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, ndim, ndim, NPY_ARRAY_CARRAY_RO);
    if (arr == NULL) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s must be a %d-dimensional array of numbers", name, ndim);
    }
    return arr;
}

/* Everything a call holds: arrays (owned), constraints, warm start, workspace. */
typedef struct {
    PyArrayObject *arrays[9];
    qp_constraints con;
    int *active, *upper, warm, max_iter;
    double *work;
    int *iwork;
} call_t;

static void call_free(call_t *c) {
    for (int i = 0; i < 9; i++) Py_XDECREF(c->arrays[i]);
    PyMem_Free(c->active);
    PyMem_Free(c->work);
    PyMem_Free(c->iwork);
}

/* Check a vector argument of length size (slot i of c->arrays); NULL data if obj is None. */
static int vector_arg(call_t *c, int slot, PyObject *obj, npy_intp size, const char *name, const double **out) {
    *out = NULL;
    if (obj == NULL || obj == Py_None) return 0;
    PyArrayObject *arr = c->arrays[slot] = as_array(obj, 1, name);
    if (arr == NULL) return -1;
    if (PyArray_DIM(arr, 0) != size) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd elements, got %zd", name, (Py_ssize_t)size,
                     (Py_ssize_t)PyArray_DIM(arr, 0));
        return -1;
    }
    *out = (const double *)PyArray_DATA(arr);
    return 0;
}

static int check_bounds(const double *lo, const double *hi, npy_intp size, const char *what) {
    for (npy_intp i = 0; i < size; i++)
        if (isnan(lo[i]) || isnan(hi[i]) || lo[i] > hi[i]) {
            PyErr_Format(PyExc_ValueError, "%s: bound %zd is NaN or its lower side above its upper side", what,
                         (Py_ssize_t)i);
            return -1;
        }
    return 0;
}

/* The constraints, warm start and workspace of an n-variable call (slots 2 ... 8). */
static int call_setup(call_t *c, int n, PyObject *lb, PyObject *ub, PyObject *d, PyObject *lo, PyObject *hi,
                      PyObject *act, PyObject *up, int max_iter) {
    c->con.n = n, c->con.p = 0;
    if (vector_arg(c, 2, lb, n, "lb", &c->con.lb) < 0 || vector_arg(c, 3, ub, n, "ub", &c->con.ub) < 0) return -1;
    if ((c->con.lb == NULL) != (c->con.ub == NULL)) {
        PyErr_SetString(PyExc_ValueError, "lb and ub must be given together (or both None)");
        return -1;
    }
    if (c->con.lb != NULL && check_bounds(c->con.lb, c->con.ub, n, "box") < 0) return -1;
    if (d != NULL && d != Py_None) {
        PyArrayObject *da = c->arrays[4] = as_array(d, 2, "d");
        if (da == NULL) return -1;
        const int p = (int)PyArray_DIM(da, 0);
        if (PyArray_DIM(da, 1) != n) {
            PyErr_Format(PyExc_ValueError, "d must have shape (p, %d), got (%d, %zd)", n, p, (Py_ssize_t)PyArray_DIM(da, 1));
            return -1;
        }
        c->con.p = p, c->con.d = (const double *)PyArray_DATA(da);
        if (vector_arg(c, 5, lo, p, "lo", &c->con.lo) < 0 || vector_arg(c, 6, hi, p, "hi", &c->con.hi) < 0) return -1;
        if (c->con.lo == NULL || c->con.hi == NULL) {
            PyErr_SetString(PyExc_ValueError, "d needs lo and hi");
            return -1;
        }
        if (check_bounds(c->con.lo, c->con.hi, p, "rows of d") < 0) return -1;
        for (int j = 0; j < p; j++) {
            double acc = 0.0;
            for (int i = 0; i < n; i++) acc += fabs(c->con.d[(size_t)j * n + i]);
            if (!(acc > 0.0) || !isfinite(acc)) {
                PyErr_Format(PyExc_ValueError, "row %d of d is zero or not finite", j);
                return -1;
            }
        }
    }
    const int p = c->con.p;
    c->max_iter = max_iter >= 0 ? max_iter : 10 * (n + p) + 10;
    c->active = PyMem_Malloc(sizeof(int) * (size_t)(2 * n + 1));
    c->work = PyMem_Malloc(sizeof(double) * (qp_work_doubles(n, p) + (size_t)n));
    c->iwork = PyMem_Malloc(sizeof(int) * qp_work_ints(n, p));
    if (c->active == NULL || c->work == NULL || c->iwork == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    c->upper = c->active + n;
    c->warm = 0;
    if (act == NULL || act == Py_None) return 0;
    PyArrayObject *ka = c->arrays[7] = (PyArrayObject *)PyArray_FROMANY(act, NPY_INT, 1, 1, NPY_ARRAY_CARRAY_RO | NPY_ARRAY_FORCECAST);
    PyArrayObject *ua = c->arrays[8] = (PyArrayObject *)PyArray_FROMANY(up, NPY_INT, 1, 1, NPY_ARRAY_CARRAY_RO | NPY_ARRAY_FORCECAST);
    if (ka == NULL || ua == NULL || PyArray_DIM(ka, 0) != PyArray_DIM(ua, 0) || PyArray_DIM(ka, 0) > n) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "warm start: active and upper must be 1-D of one length <= %d", n);
        return -1;
    }
    c->warm = (int)PyArray_DIM(ka, 0);
    memcpy(c->active, PyArray_DATA(ka), sizeof(int) * (size_t)c->warm);
    memcpy(c->upper, PyArray_DATA(ua), sizeof(int) * (size_t)c->warm);
    return 0;
}

/* (x, active, upper, multipliers, iterations, status) of a finished call. */
static PyObject *call_result(call_t *c, const double *x, const double *u, const qp_info *info) {
    if (info->status == QP_INVALID) {
        PyErr_SetString(PyExc_ValueError, "warm start: a constraint index repeated or out of range");
        return NULL;
    }
    const npy_intp n = c->con.n, q = info->n_active;
    PyArrayObject *xa = (PyArrayObject *)PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    PyArrayObject *ka = (PyArrayObject *)PyArray_SimpleNew(1, &q, NPY_INT64);
    PyArrayObject *ua = (PyArrayObject *)PyArray_SimpleNew(1, &q, NPY_BOOL);
    PyArrayObject *ma = (PyArrayObject *)PyArray_SimpleNew(1, &q, NPY_DOUBLE);
    if (xa == NULL || ka == NULL || ua == NULL || ma == NULL) {
        Py_XDECREF(xa), Py_XDECREF(ka), Py_XDECREF(ua), Py_XDECREF(ma);
        return NULL;
    }
    memcpy(PyArray_DATA(xa), x, sizeof(double) * (size_t)n);
    memcpy(PyArray_DATA(ma), u, sizeof(double) * (size_t)q);
    for (npy_intp i = 0; i < q; i++) {
        ((npy_int64 *)PyArray_DATA(ka))[i] = c->active[i];
        ((npy_bool *)PyArray_DATA(ua))[i] = (npy_bool)(c->upper[i] != 0);
    }
    return Py_BuildValue("(NNNNii)", xa, ka, ua, ma, info->iterations, info->status);
}

static char *solve_kwlist[] = {"", "", "lb", "ub", "d", "lo", "hi", "active", "upper", "max_iter", NULL};

/* The stacked system [a | b] copied column-major into aug (m x (n+1)). */
static double *stacked_copy(PyArrayObject *a, PyArrayObject *b, int *m_out, int *n_out) {
    if (PyArray_DIM(b, 0) != PyArray_DIM(a, 0) || PyArray_DIM(a, 0) < PyArray_DIM(a, 1) || PyArray_DIM(a, 1) < 1) {
        PyErr_Format(PyExc_ValueError, "need a (m, n) with m >= n >= 1 and b (m,), got a (%zd, %zd), b (%zd,)",
                     (Py_ssize_t)PyArray_DIM(a, 0), (Py_ssize_t)PyArray_DIM(a, 1), (Py_ssize_t)PyArray_DIM(b, 0));
        return NULL;
    }
    const int m = (int)PyArray_DIM(a, 0), n = (int)PyArray_DIM(a, 1);
    double *aug = PyMem_Malloc(sizeof(double) * (size_t)m * (n + 1));
    if (aug == NULL) return (double *)PyErr_NoMemory();
    const double *src = PyArray_DATA(a), *rhs = PyArray_DATA(b);
    for (int i = 0; i < m; i++)
        for (int c = 0; c < n; c++) aug[(size_t)c * m + i] = src[(size_t)i * n + c];
    memcpy(aug + (size_t)n * m, rhs, sizeof(double) * (size_t)m);
    *m_out = m, *n_out = n;
    return aug;
}

static PyObject *py_solve_least_squares(PyObject *self, PyObject *args, PyObject *kwargs) {
    PyObject *a_obj, *b_obj, *lb = NULL, *ub = NULL, *d = NULL, *lo = NULL, *hi = NULL, *act = NULL, *up = NULL;
    int max_iter = -1;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OO|OOOOOOOi", solve_kwlist, &a_obj, &b_obj, &lb, &ub, &d, &lo,
                                     &hi, &act, &up, &max_iter))
        return NULL;
    call_t c = {0};
    PyObject *out = NULL;
    double *aug = NULL, *lapack = NULL;
    int m, n;
    if ((c.arrays[0] = as_array(a_obj, 2, "a")) == NULL || (c.arrays[1] = as_array(b_obj, 1, "b")) == NULL ||
        (aug = stacked_copy(c.arrays[0], c.arrays[1], &m, &n)) == NULL ||
        call_setup(&c, n, lb, ub, d, lo, hi, act, up, max_iter) < 0)
        goto done;
    const int lwork = qp_geqrf_lwork(qp_dgeqrf, m, n + 1);
    lapack = PyMem_Malloc(sizeof(double) * (size_t)(lwork + 3 * n + 1));
    if (lapack == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *tau = lapack + lwork, *x = tau + n + 1, *u = x + n;
    qp_info info = {.n_active = c.warm};
    qp_solve_least_squares(m, n, aug, m, &c.con, c.max_iter, qp_dgeqrf, tau, lapack, lwork, x, c.active, c.upper,
                           u, &info, c.work, c.iwork);
    out = call_result(&c, x, u, &info);
done:
    PyMem_Free(aug);
    PyMem_Free(lapack);
    call_free(&c);
    return out;
}

static PyObject *py_solve_triangular(PyObject *self, PyObject *args, PyObject *kwargs) {
    PyObject *r_obj, *v_obj, *lb = NULL, *ub = NULL, *d = NULL, *lo = NULL, *hi = NULL, *act = NULL, *up = NULL;
    int max_iter = -1;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OO|OOOOOOOi", solve_kwlist, &r_obj, &v_obj, &lb, &ub, &d, &lo,
                                     &hi, &act, &up, &max_iter))
        return NULL;
    call_t c = {0};
    PyObject *out = NULL;
    double *rt = NULL;
    if ((c.arrays[0] = as_array(r_obj, 2, "r")) == NULL || (c.arrays[1] = as_array(v_obj, 1, "v0")) == NULL) goto done;
    const int n = (int)PyArray_DIM(c.arrays[0], 0);
    if (n < 1 || PyArray_DIM(c.arrays[0], 1) != n || PyArray_DIM(c.arrays[1], 0) != n) {
        PyErr_SetString(PyExc_ValueError, "need r (n, n) and v0 (n,) with n >= 1");
        goto done;
    }
    if (call_setup(&c, n, lb, ub, d, lo, hi, act, up, max_iter) < 0) goto done;
    rt = PyMem_Malloc(sizeof(double) * (size_t)n * (n + 2));
    if (rt == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const double *src = PyArray_DATA(c.arrays[0]);
    for (int i = 0; i < n; i++) /* column-major copy of the upper triangle */
        for (int k = 0; k < n; k++) rt[(size_t)k * n + i] = k >= i ? src[(size_t)i * n + k] : 0.0;
    double *x = rt + (size_t)n * n, *u = x + n;
    qp_info info = {.n_active = c.warm};
    qp_solve_triangular(n, rt, n, PyArray_DATA(c.arrays[1]), &c.con, c.max_iter, x, c.active, c.upper, u, &info,
                        c.work, c.iwork);
    out = call_result(&c, x, u, &info);
done:
    PyMem_Free(rt);
    call_free(&c);
    return out;
}

static PyObject *py_lstsq(PyObject *self, PyObject *args) {
    PyObject *a_obj, *b_obj;
    if (!PyArg_ParseTuple(args, "OO", &a_obj, &b_obj)) return NULL;
    PyArrayObject *a = as_array(a_obj, 2, "a"), *b = a != NULL ? as_array(b_obj, 1, "b") : NULL;
    PyObject *out = NULL;
    double *aug = NULL, *lapack = NULL;
    int m, n;
    if (b == NULL || (aug = stacked_copy(a, b, &m, &n)) == NULL) goto done;
    int lwork = qp_geqrf_lwork(qp_dgeqrf, m, n + 1), cols = n + 1, info = 0;
    if ((lapack = PyMem_Malloc(sizeof(double) * (size_t)(lwork + n + 1))) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    qp_dgeqrf(&m, &cols, aug, &m, lapack + lwork, lapack, &lwork, &info);
    const npy_intp nn = n;
    PyArrayObject *xa = (PyArrayObject *)PyArray_SimpleNew(1, &nn, NPY_DOUBLE);
    if (xa == NULL) goto done;
    double *v = PyArray_DATA(xa);
    memcpy(v, aug + (size_t)n * m, sizeof(double) * (size_t)n);
    for (int c = n - 1; c >= 0; c--) { /* R v = (Q^T b)[:n] */
        const double *rc = aug + (size_t)c * m;
        v[c] /= rc[c];
        for (int i = 0; i < c; i++) v[i] -= v[c] * rc[i];
    }
    out = (PyObject *)xa;
done:
    Py_XDECREF(a);
    Py_XDECREF(b);
    PyMem_Free(aug);
    PyMem_Free(lapack);
    return out;
}

/* The stacked system (19) of gpc._stacked_system, [Qy G M | Qy (w - F x); Qu | 0], in the two
 * blocks of LAPACK's triangular-pentagonal QR, column-major: tri ((cols + 1) x (cols + 1), upper
 * triangular) = [Qu 0; 0 0] and top (rows x (cols + 1), rows = (N - N_o) ny, cols = N_u nu) =
 * [Qy G M | Qy (w - F x)]: G's first N_u nu columns, the last free move's summed with the held
 * ones beyond N_u (held), the rows from N_o ny on. */
static void criterion_stack(const double *f, const double *g, const double *x, const double *w, const double *qy,
                            const double *qu, int n, int ny, int nu, int nx, int n_o, int n_u, int held, double *tri,
                            double *top) {
    const int r0 = n_o * ny, rows = (n - n_o) * ny, cols = n_u * nu, gcols = n * nu;
    memset(tri, 0, sizeof(double) * (size_t)(cols + 1) * (cols + 1));
    for (int c = 0; c < cols; c++) {
        double *dst = top + (size_t)c * rows;
        const int last = held && c >= (n_u - 1) * nu, ci = c % nu;
        for (int i = 0; i < rows; i++) {
            const double *grow = g + (size_t)(r0 + i) * gcols;
            double v = grow[c];
            if (last) /* the moves beyond N_u equal the last free one: their columns summed into it */
                for (int l = n_u; l < n; l++) v += grow[l * nu + ci];
            dst[i] = qy[r0 + i] * v; /* Qy G M, eq. (19) */
        }
        tri[(size_t)c * (cols + 1) + c] = qu[c]; /* Qu, eq. (19) */
    }
    double *rhs = top + (size_t)cols * rows;
    for (int i = 0; i < rows; i++) { /* Qy (w - F x), eq. (19) */
        const double *frow = f + (size_t)(r0 + i) * nx;
        double fx = 0.0;
        for (int k = 0; k < nx; k++) fx += frow[k] * x[k];
        rhs[i] = qy[r0 + i] * (w[r0 + i] - fx);
    }
}

/* A vector of `size` entries from a 1-D array of 1, `width` or `size` entries (a scalar, one per
 * component, or all), into out: 0, or -1 with ValueError set. */
static int broadcast(PyArrayObject *a, int size, int width, double *out, const char *name) {
    const npy_intp k = PyArray_DIM(a, 0);
    if (k != 1 && k != width && k != size) {
        PyErr_Format(PyExc_ValueError, "%s must have 1, %d or %d entries, got %zd", name, width, size, (Py_ssize_t)k);
        return -1;
    }
    const double *v = PyArray_DATA(a);
    for (int i = 0; i < size; i++) out[i] = v[k == size ? i : (k == 1 ? 0 : i % width)];
    return 0;
}

/* criterion_bounded(f, g, x, w, qy, qu, n, ny, nu, n_o, n_u, hold, lb, ub, max_iter) -> (v, iterations,
 * status): gpc.solve_criterion_bounded's minimiser V (N_u nu,) of (17)-(19) within lb <= V <= ub.
 * The stacked system is formed here (criterion_stack) and factored by LAPACK's dtpqrt, which
 * takes the diagonal Qu block as the triangle it is; then the QP of solve_least_squares on the
 * factor. f (N ny, nx), g (N ny, N nu), x (nx,), w (N ny,): float arrays the caller has checked
 * (gpc.solve_criterion_bounded); qy (1, ny or N ny entries), qu, lb, ub (1, nu or N_u nu) as
 * checked there, broadcast here (ValueError if lb > ub somewhere); hold: the moves beyond N_u
 * held (else zero). */
static PyObject *py_criterion_bounded(PyObject *self, PyObject *args) {
    PyObject *obj[8];
    int n, ny, nu, n_o, n_u, hold, max_iter;
    if (!PyArg_ParseTuple(args, "OOOOOOiiiiipOOi", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4], &obj[5], &n, &ny, &nu,
                          &n_o, &n_u, &hold, &obj[6], &obj[7], &max_iter))
        return NULL;
    static const char *names[8] = {"f", "g", "x", "w", "qy", "qu", "lb", "ub"};
    static const int dims[8] = {2, 2, 1, 1, 1, 1, 1, 1};
    call_t c = {0};
    PyObject *out = NULL;
    double *buf = NULL;
    for (int i = 0; i < 8; i++)
        if ((c.arrays[i] = as_array(obj[i], dims[i], names[i])) == NULL) goto done;
    PyArrayObject *fa = c.arrays[0], *ga = c.arrays[1], *xa = c.arrays[2], *wa = c.arrays[3];
    const int nx = (int)PyArray_DIM(xa, 0), cols = n_u * nu, rows = (n - n_o) * ny, nc = cols + 1;
    if (n < 1 || ny < 1 || nu < 1 || n_o < 0 || n_o >= n || n_u < 1 || n_u > n || PyArray_DIM(fa, 0) != n * ny ||
        PyArray_DIM(fa, 1) != nx || PyArray_DIM(ga, 0) != n * ny || PyArray_DIM(ga, 1) != n * nu ||
        PyArray_DIM(wa, 0) != n * ny) {
        PyErr_SetString(PyExc_ValueError, "criterion_bounded: shapes do not fit N, ny, nu, N_o, N_u");
        goto done;
    }
    /* The workspace of a box-only QP (the box is set below; no rows of D, no warm start). */
    if (call_setup(&c, cols, NULL, NULL, NULL, NULL, NULL, NULL, NULL, max_iter) < 0) goto done;
    int nb = nc < 8 ? nc : 8, l = 0, m = rows, lda = nc, ldb = rows, ldt = nb, info_f = 0; /* nb: measured */
    const size_t need = (size_t)nc * nc + (size_t)rows * nc + (size_t)nb * nc * 2 + (size_t)5 * cols + (size_t)n * ny;
    if ((buf = PyMem_Malloc(sizeof(double) * need)) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *tri = buf, *top = tri + (size_t)nc * nc, *t = top + (size_t)rows * nc, *work = t + (size_t)nb * nc;
    double *xs = work + (size_t)nb * nc, *u = xs + cols, *qu = u + cols, *lb = qu + cols, *ub = lb + cols;
    double *qy = ub + cols;
    if (broadcast(c.arrays[4], n * ny, ny, qy, "qy") < 0 || broadcast(c.arrays[5], cols, nu, qu, "qu") < 0 ||
        broadcast(c.arrays[6], cols, nu, lb, "lb") < 0 || broadcast(c.arrays[7], cols, nu, ub, "ub") < 0 ||
        check_bounds(lb, ub, cols, "box") < 0)
        goto done;
    c.con.lb = lb, c.con.ub = ub;
    criterion_stack(PyArray_DATA(fa), PyArray_DATA(ga), PyArray_DATA(xa), PyArray_DATA(wa), qy, qu, n, ny, nu, nx,
                    n_o, n_u, hold && n_u < n, tri, top);
    int ncol = nc;
    qp_dtpqrt(&m, &ncol, &l, &nb, tri, &lda, top, &ldb, t, &ldt, work, &info_f); /* R of [Qu 0; Qy G M r] */
    qp_info info = {.n_active = 0};
    qp_solve_factored(rows + cols, cols, tri, lda, info_f, &c.con, c.max_iter, xs, c.active, c.upper, u, &info, c.work,
                      c.iwork);
    const npy_intp nv = cols;
    PyObject *v = PyArray_SimpleNew(1, &nv, NPY_DOUBLE);
    if (v != NULL) {
        memcpy(PyArray_DATA((PyArrayObject *)v), xs, sizeof(double) * (size_t)cols);
        out = Py_BuildValue("(Nii)", v, info.iterations, info.status);
    }
done:
    PyMem_Free(buf);
    call_free(&c);
    return out;
}

static PyObject *py_shift_active(PyObject *self, PyObject *args) {
    PyObject *act, *up;
    int nu, n;
    if (!PyArg_ParseTuple(args, "OOii", &act, &up, &nu, &n)) return NULL;
    PyArrayObject *ka = (PyArrayObject *)PyArray_FROMANY(act, NPY_INT, 1, 1, NPY_ARRAY_ENSURECOPY | NPY_ARRAY_FORCECAST);
    PyArrayObject *ua = ka != NULL ? (PyArrayObject *)PyArray_FROMANY(up, NPY_INT, 1, 1,
                                                                        NPY_ARRAY_ENSURECOPY | NPY_ARRAY_FORCECAST) : NULL;
    PyObject *out = NULL;
    if (ua != NULL && PyArray_DIM(ka, 0) == PyArray_DIM(ua, 0)) {
        const npy_intp kept = qp_shift_active(PyArray_DATA(ka), PyArray_DATA(ua), (int)PyArray_DIM(ka, 0), nu, n);
        PyArrayObject *ko = (PyArrayObject *)PyArray_SimpleNew(1, &kept, NPY_INT64);
        PyArrayObject *uo = (PyArrayObject *)PyArray_SimpleNew(1, &kept, NPY_BOOL);
        if (ko != NULL && uo != NULL) {
            for (npy_intp i = 0; i < kept; i++) {
                ((npy_int64 *)PyArray_DATA(ko))[i] = ((int *)PyArray_DATA(ka))[i];
                ((npy_bool *)PyArray_DATA(uo))[i] = (npy_bool)(((int *)PyArray_DATA(ua))[i] != 0);
            }
            out = Py_BuildValue("(NN)", ko, uo);
        } else {
            Py_XDECREF(ko), Py_XDECREF(uo);
        }
    } else if (ua != NULL) {
        PyErr_SetString(PyExc_ValueError, "active and upper must have one length");
    }
    Py_XDECREF(ka);
    Py_XDECREF(ua);
    return out;
}

static PyMethodDef qp_methods[] = {
    {"solve_least_squares", (PyCFunction)(void (*)(void))py_solve_least_squares, METH_VARARGS | METH_KEYWORDS,
     "solve_least_squares(a, b, lb, ub, d=None, lo=None, hi=None, active=None, upper=None, max_iter=-1) -> "
     "(x, active, upper, multipliers, iterations, status): min 1/2 ||a v - b||^2 under the constraints."},
    {"solve_triangular", (PyCFunction)(void (*)(void))py_solve_triangular, METH_VARARGS | METH_KEYWORDS,
     "solve_triangular(r, v0, lb, ub, d=None, ...) -> as solve_least_squares: min 1/2 ||r (v - v0)||^2."},
    {"lstsq", (PyCFunction)py_lstsq, METH_VARARGS,
     "lstsq(a, b) -> x: the unbounded least-squares solution (dgeqrf of [a | b], back substitution)."},
    {"criterion_bounded", (PyCFunction)py_criterion_bounded, METH_VARARGS,
     "criterion_bounded(f, g, x, w, qy, qu, n, ny, nu, n_o, n_u, hold, lb, ub, max_iter) -> (v, iterations, "
     "status): gpc.solve_criterion_bounded's free moves, the stacked system (19) formed in C."},
    {"shift_active", (PyCFunction)py_shift_active, METH_VARARGS,
     "shift_active(active, upper, nu, n) -> (active, upper): the active box bounds moved one step on."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef qp_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.controllers._qp",
    "The dual active-set QP of _qp.h (controllers.qp in C), wrapped for tests and benchmarks.", -1, qp_methods,
};

PyMODINIT_FUNC PyInit__qp(void) {
    import_array();
    if (load_dgeqrf() < 0) return NULL;
    return PyModule_Create(&qp_module);
}
