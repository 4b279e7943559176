/* The GPC kernel's object: horizons, weights, series coefficients and workspaces.
 * Part of sliding_star._kernels: included once by _kernels.c, after the parts before it. */
/* =================================================================================== GPC */
#define SERIES_ORDER 24   /* controllers.predictor.SERIES_ORDER */
#define SERIES_RADIUS 2.0 /* controllers.predictor.SERIES_RADIUS */

typedef struct {
    PyObject_HEAD
    ModelObject *model;
    PyObject *coef_obj, *qy_obj, *qu_obj;
    const double *coef;      /* (3N, SERIES_ORDER + 3): SecondOrderPredictor.coefficients */
    const double *qy, *qu;   /* (rows_g,), (cols,) */
    double qy_common;        /* the common output weight, NaN if the weights differ */
    double ts, eps, qu_min, qu_sq, tol;
    int n, n_o, n_u, nu, incremental, rows_g, cols, m, lwork;
    int ready;                             /* 1 once __init__ has succeeded (buffers match sizes) */
    double *z, *aug, *tau, *work, *r_copy; /* workspaces */
    double *scratch;                       /* (SERIES_ORDER + 3, 2 + 2 nu): products of markov */
    double *wbuf, *freebuf, *vbuf;         /* w (2N), free response (2N), moves (cols) */
} GPCObject;

static void GPC_dealloc(GPCObject *self) {
    Py_XDECREF(self->model);
    Py_XDECREF(self->coef_obj);
    Py_XDECREF(self->qy_obj);
    Py_XDECREF(self->qu_obj);
    PyMem_Free(self->z);
    PyMem_Free(self->aug);
    PyMem_Free(self->tau);
    PyMem_Free(self->work);
    PyMem_Free(self->r_copy);
    PyMem_Free(self->scratch);
    PyMem_Free(self->wbuf);
    PyMem_Free(self->freebuf);
    PyMem_Free(self->vbuf);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* The workspaces of a GPC kernel: the gathered values z, the F-ordered [Qy G M | r; Qu | 0], tau,
 * the LAPACK work array (its size queried); 0, or -1 with MemoryError set. */
static int GPC_alloc(GPCObject *self) {
    const int n = self->n, nu = self->nu;
    const npy_intp zsize = 2 * (npy_intp)n * 2 * nu; /* H and H_sum by input column */
    int ncol = self->cols + 1;
    PyMem_Free(self->wbuf);
    PyMem_Free(self->freebuf);
    PyMem_Free(self->vbuf);
    PyMem_Free(self->z);
    PyMem_Free(self->aug);
    PyMem_Free(self->tau);
    PyMem_Free(self->work);
    PyMem_Free(self->r_copy);
    PyMem_Free(self->scratch);
    self->z = PyMem_Calloc((size_t)zsize, sizeof(double));
    self->aug = PyMem_Calloc((size_t)self->m * ncol, sizeof(double));
    self->tau = PyMem_Calloc((size_t)ncol, sizeof(double));
    self->r_copy = PyMem_Calloc((size_t)self->m * ncol, sizeof(double));
    self->scratch = PyMem_Calloc((size_t)(SERIES_ORDER + 3) * (2 + 2 * nu), sizeof(double));
    self->wbuf = PyMem_Calloc((size_t)2 * n, sizeof(double));
    self->freebuf = PyMem_Calloc((size_t)2 * n, sizeof(double));
    self->vbuf = PyMem_Calloc((size_t)self->cols, sizeof(double));
    if (!self->z || !self->aug || !self->tau || !self->r_copy || !self->scratch || !self->wbuf || !self->freebuf ||
        !self->vbuf) {
        PyErr_NoMemory();
        return -1;
    }
    /* Workspace query; the same lwork as SciPy's geqrf wrapper (3 (cols + 1)) if that is larger. */
    int m = self->m, info = 0, query = -1;
    double best = 0.0;
    dgeqrf_(&m, &ncol, self->aug, &m, self->tau, &best, &query, &info);
    self->lwork = (int)best > 3 * ncol ? (int)best : 3 * ncol;
    self->work = PyMem_Calloc((size_t)self->lwork, sizeof(double));
    if (!self->work) {
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

static int GPC_init(GPCObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"model", "n", "n_o", "n_u", "nu", "incremental", "ts", "eps",
                             "coef", "qy", "qu", NULL};
    PyObject *model, *coef, *qy, *qu;
    self->ready = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!iiiipddOOO", kwlist, &ModelType, &model, &self->n, &self->n_o,
                                     &self->n_u, &self->nu, &self->incremental, &self->ts, &self->eps, &coef,
                                     &qy, &qu))
        return -1;
    const int n = self->n, nu = self->nu;
    if (n < 1 || self->n_o < 0 || self->n_o >= n || self->n_u < 1 || self->n_u > n || (nu != 2 && nu != 3)) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel: horizons or input count out of range");
        return -1;
    }
    self->rows_g = (n - self->n_o) * 2;
    self->cols = self->n_u * nu;
    self->m = self->rows_g + self->cols;
    self->coef = contiguous_doubles(coef, (npy_intp)3 * n * (SERIES_ORDER + 3), "coef");
    if (self->coef == NULL) return -1;
    self->qy = contiguous_doubles(qy, self->rows_g, "qy");
    self->qu = contiguous_doubles(qu, self->cols, "qu");
    if (self->qy == NULL || self->qu == NULL) return -1;
    /* One weight common to every output row is folded into the gathered values (NaN: none). */
    self->qy_common = self->qy[0];
    for (int i = 1; i < self->rows_g; i++)
        if (self->qy[i] != self->qy[0]) self->qy_common = NAN;
    self->qu_min = INFINITY;
    self->qu_sq = 0.0;
    for (int i = 0; i < self->cols; i++) {
        self->qu_min = fmin(self->qu_min, self->qu[i]);
        self->qu_sq += self->qu[i] * self->qu[i];
    }
    if (!(self->qu_min > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel needs every qu > 0 (full column rank)");
        return -1;
    }
    self->tol = (double)(self->m > self->cols ? self->m : self->cols) * 2.220446049250313e-16;
    Py_INCREF(model);
    Py_XSETREF(self->model, (ModelObject *)model);
    Py_INCREF(coef);
    Py_XSETREF(self->coef_obj, coef);
    Py_INCREF(qy);
    Py_XSETREF(self->qy_obj, qy);
    Py_INCREF(qu);
    Py_XSETREF(self->qu_obj, qu);
    if (GPC_alloc(self) < 0) return -1;
    self->ready = 1;
    return 0;
}

static int GPC_check_ready(const GPCObject *self) {
    if (self->ready) return 0;
    PyErr_SetString(PyExc_RuntimeError, "GPC kernel used before a successful __init__");
    return -1;
}

