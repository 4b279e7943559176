/* The GPC kernel's object: horizons, weights, series coefficients and workspaces.
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */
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
    int tail;                              /* moves beyond N_u: RIC_TAIL_HOLD or RIC_TAIL_ZERO */
    int bounded;                           /* 1: drive forces within +-limit inside the optimisation */
    double limit[3];                       /* drive force limits [N] (bounded) */
    double inc_limit;                      /* bound on the drive-force increments [N] (> 0), or 0: none */
    int outputs;                           /* 1: predicted positions within [out_lo, out_hi] */
    double out_lo[2], out_hi[2];           /* their box [m] */
    int constrained;                       /* bounded, inc_limit or outputs: the step may need the QP */
    int p;                                 /* rows of D: N_u nu increments, then 2N outputs */
    double *dmat, *dlo, *dhi;              /* D (p, cols) row-major, its bounds (p,) */
    int ready;                             /* 1 once __init__ has succeeded (buffers match sizes) */
    double *z, *aug, *tau, *work;          /* workspaces of the stacked system (19) */
    double *scratch;                       /* (SERIES_ORDER + 3, 2 + 2 nu): products of markov */
    double *wbuf, *freebuf, *vbuf;         /* w (2N), free response (2N), moves (cols) */
    double *ric_work, *ric_qy;             /* Riccati workspace; qy per step (N, 2), 0 up to N_o */
    double *qp_work, *qp_x, *qp_mult, *lb, *ub; /* the bounded QP: workspace, minimiser, multipliers, box */
    int *qp_iwork, *active, *upper;        /* its index workspace; the active set kept between steps */
    int n_active;                          /* size of the kept active set (warm start) */
    int estimating;                        /* 1: control() runs the state estimate (est) */
    Estimate est;                          /* the readings, the velocity estimate, the forces applied */
} GPCObject;

static void GPC_free_solvers(GPCObject *self) {
    PyMem_Free(self->ric_work);
    PyMem_Free(self->ric_qy);
    PyMem_Free(self->qp_work);
    PyMem_Free(self->qp_x);
    PyMem_Free(self->qp_mult);
    PyMem_Free(self->lb);
    PyMem_Free(self->ub);
    PyMem_Free(self->dmat);
    PyMem_Free(self->dlo);
    PyMem_Free(self->dhi);
    PyMem_Free(self->qp_iwork);
    PyMem_Free(self->active);
    PyMem_Free(self->upper);
}

/* The dimensions of the criterion (17) on the model (10) (4 states) or (14) (6 states). */
static ric_dims GPC_dims(const GPCObject *self) {
    ric_dims d = {self->incremental ? 6 : 4, self->nu, 2, self->n, self->n_o, self->n_u, self->tail};
    return d;
}

/* The workspaces of the Riccati recursion and of the bounded QP; 0, or -1 with MemoryError set. */
static int GPC_alloc_solvers(GPCObject *self) {
    const ric_dims d = GPC_dims(self);
    const int cols = self->cols, n = self->n, p = self->p;
    GPC_free_solvers(self);
    self->ric_work = PyMem_Calloc(ric_workspace_size(&d), sizeof(double));
    self->ric_qy = PyMem_Calloc((size_t)2 * n, sizeof(double));
    self->qp_work = PyMem_Calloc(qp_work_doubles(cols, p) + (size_t)cols, sizeof(double));
    self->dmat = PyMem_Calloc((size_t)(p > 0 ? p : 1) * cols, sizeof(double));
    self->dlo = PyMem_Calloc((size_t)(p > 0 ? p : 1), sizeof(double));
    self->dhi = PyMem_Calloc((size_t)(p > 0 ? p : 1), sizeof(double));
    self->qp_x = PyMem_Calloc((size_t)cols, sizeof(double));
    self->qp_mult = PyMem_Calloc((size_t)(cols + p), sizeof(double));
    self->lb = PyMem_Calloc((size_t)cols, sizeof(double));
    self->ub = PyMem_Calloc((size_t)cols, sizeof(double));
    self->qp_iwork = PyMem_Calloc(qp_work_ints(cols, p), sizeof(int));
    self->active = PyMem_Calloc((size_t)(cols + p), sizeof(int));
    self->upper = PyMem_Calloc((size_t)(cols + p), sizeof(int));
    if (!self->ric_work || !self->ric_qy || !self->qp_work || !self->qp_x || !self->qp_mult || !self->lb ||
        !self->ub || !self->dmat || !self->dlo || !self->dhi || !self->qp_iwork || !self->active || !self->upper) {
        PyErr_NoMemory();
        return -1;
    }
    for (int r = 0; r < self->rows_g; r++) self->ric_qy[2 * self->n_o + r] = self->qy[r];
    self->n_active = 0;
    return 0;
}

static void GPC_dealloc(GPCObject *self) {
    Py_XDECREF(self->model);
    Py_XDECREF(self->coef_obj);
    Py_XDECREF(self->qy_obj);
    Py_XDECREF(self->qu_obj);
    PyMem_Free(self->z);
    PyMem_Free(self->aug);
    PyMem_Free(self->tau);
    PyMem_Free(self->work);
    PyMem_Free(self->scratch);
    PyMem_Free(self->wbuf);
    PyMem_Free(self->freebuf);
    PyMem_Free(self->vbuf);
    GPC_free_solvers(self);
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
    PyMem_Free(self->scratch);
    /* The stacked system (19) is formed only by a step with inequalities, when one is violated. */
    self->z = PyMem_Calloc(self->constrained ? (size_t)zsize : 1, sizeof(double));
    self->aug = PyMem_Calloc(self->constrained ? (size_t)self->m * ncol : 1, sizeof(double));
    self->tau = PyMem_Calloc((size_t)ncol, sizeof(double));
    self->scratch = PyMem_Calloc((size_t)(SERIES_ORDER + 3) * (2 + 2 * nu), sizeof(double));
    self->wbuf = PyMem_Calloc((size_t)2 * n, sizeof(double));
    self->freebuf = PyMem_Calloc((size_t)2 * n, sizeof(double));
    self->vbuf = PyMem_Calloc((size_t)self->cols, sizeof(double));
    if (!self->z || !self->aug || !self->tau || !self->scratch || !self->wbuf || !self->freebuf ||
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

/* increment_limit (drive forces, full actions) and output_bounds ((2, 2): lower row, upper row [m]). */
static int GPC_init_inequalities(GPCObject *self, PyObject *outb) {
    double box[4] = {0.0, 0.0, 0.0, 0.0};
    self->outputs = outb != Py_None;
    if (self->outputs && read_flat(outb, box, 4, "output_bounds") < 0) return -1;
    self->out_lo[0] = box[0], self->out_lo[1] = box[1], self->out_hi[0] = box[2], self->out_hi[1] = box[3];
    if (!(self->inc_limit >= 0.0) || (self->inc_limit > 0.0 && (self->nu != 3 || self->incremental)) ||
        (self->outputs && self->incremental)) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel: increment_limit (>= 0, drive forces) and output_bounds "
                                          "need full actions");
        return -1;
    }
    return 0;
}

/* The state estimate of control(): velocity (an index of controllers.velocity.ESTIMATES, -1: none),
 * the observer gain (2,) (or None) and the drive limits (3,) [N] (or None: unlimited). */
static int GPC_init_estimate(GPCObject *self, int velocity, PyObject *gain, PyObject *flimit) {
    double g[2] = {0.0, 0.0}, lim[3] = {INFINITY, INFINITY, INFINITY};
    self->estimating = velocity >= 0;
    if (!self->estimating) return 0;
    if ((gain != Py_None && read_vector(gain, g, 2, "gain") < 0) ||
        (flimit != Py_None && read_vector(flimit, lim, 3, "force_limit") < 0))
        return -1;
    if (est_init(&self->est, velocity, 2, 3, self->ts, g, lim) < 0) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel: velocity must be an index of controllers.velocity.ESTIMATES");
        return -1;
    }
    return 0;
}

static int GPC_init(GPCObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"model", "n", "n_o", "n_u", "nu", "incremental", "ts", "eps",
                             "coef", "qy", "qu", "tail", "limit", "increment_limit", "output_bounds",
                             "velocity", "gain", "force_limit", NULL};
    PyObject *model, *coef, *qy, *qu, *limit = Py_None, *outb = Py_None, *gain = Py_None, *flimit = Py_None;
    int velocity = -1;
    self->inc_limit = 0.0;
    self->ready = 0;
    self->tail = RIC_TAIL_HOLD;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!iiiipddOOO|iOdOiOO", kwlist, &ModelType, &model, &self->n,
                                     &self->n_o, &self->n_u, &self->nu, &self->incremental, &self->ts, &self->eps,
                                     &coef, &qy, &qu, &self->tail, &limit, &self->inc_limit, &outb, &velocity,
                                     &gain, &flimit))
        return -1;
    if (GPC_init_inequalities(self, outb) < 0 || GPC_init_estimate(self, velocity, gain, flimit) < 0) return -1;
    self->bounded = limit != Py_None;
    if (self->bounded && (read_vector(limit, self->limit, 3, "limit") < 0)) return -1;
    if (self->bounded && (self->nu != 3 || self->incremental)) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel: limit needs full actions designed as drive forces (nu = 3)");
        return -1;
    }
    if (self->tail != RIC_TAIL_HOLD && self->tail != RIC_TAIL_ZERO) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel: tail must be 0 (hold) or 1 (zero)");
        return -1;
    }
    const int n = self->n, nu = self->nu;
    if (n < 1 || self->n_o < 0 || self->n_o >= n || self->n_u < 1 || self->n_u > n || (nu != 2 && nu != 3)) {
        PyErr_SetString(PyExc_ValueError, "GPC kernel: horizons or input count out of range");
        return -1;
    }
    self->rows_g = (n - self->n_o) * 2;
    self->cols = self->n_u * nu;
    self->constrained = self->bounded || self->inc_limit > 0.0 || self->outputs;
    self->p = (self->inc_limit > 0.0 ? self->cols : 0) + (self->outputs ? 2 * n : 0);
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
    if (GPC_alloc(self) < 0 || GPC_alloc_solvers(self) < 0) return -1;
    self->ready = 1;
    return 0;
}

static int GPC_check_ready(const GPCObject *self) {
    if (self->ready) return 0;
    PyErr_SetString(PyExc_RuntimeError, "GPC kernel used before a successful __init__");
    return -1;
}

