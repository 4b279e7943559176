/* One GPC step (GPC.step) and the GPC type.
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */
/* The inputs of one step, parsed from GPC.step's arguments. */
typedef struct {
    double y[2], p[2], pp[2]; /* y(k), y(k-1), y(k-2) [m] */
    double mask[3];           /* 1: drive in use, 0: failed */
    int masked;
    double *action_out;       /* u(k-1) of the incremental GPC, updated in place (or NULL) */
    double last_u[3];         /* with increment_limit: the last drive command u(k-1) [N] */
    int has_last;             /* 0: none given (the first step: u(k-1) = u_g, at rest) */
    const double *past;       /* (past_rows, nu) inputs designed since a delayed reading, or NULL */
    int past_rows;
} StepInput;

/* The reference window w (N, 2), any strides, into self->wbuf; 0 or -1 with an error set. */
static int read_window(GPCObject *self, PyObject *wobj) {
    const int n = self->n;
    if (!PyArray_Check(wobj) || PyArray_TYPE((PyArrayObject *)wobj) != NPY_DOUBLE ||
        PyArray_NDIM((PyArrayObject *)wobj) != 2 || PyArray_DIM((PyArrayObject *)wobj, 0) != n ||
        PyArray_DIM((PyArrayObject *)wobj, 1) != 2) {
        PyErr_Format(PyExc_TypeError, "w must be a float64 array of shape (%d, 2)", n);
        return -1;
    }
    PyArrayObject *wa = (PyArrayObject *)wobj;
    const char *base = PyArray_BYTES(wa);
    const npy_intp s0 = PyArray_STRIDE(wa, 0), s1 = PyArray_STRIDE(wa, 1);
    for (int j = 0; j < n; j++) {
        self->wbuf[2 * j] = *(const double *)(base + j * s0);
        self->wbuf[2 * j + 1] = *(const double *)(base + j * s0 + s1);
    }
    return 0;
}

/* The arguments w, action[, past[, mask]] of GPC.step and GPC.control (args[0 ... nargs-1]) into
 * `in` and self->wbuf; 0 or -1 with an error set. */
static int parse_inputs(GPCObject *self, PyObject *const *args, Py_ssize_t nargs, StepInput *in) {
    const int nu = self->nu;
    in->mask[0] = in->mask[1] = in->mask[2] = 1.0;
    in->masked = nargs >= 4 && args[3] != Py_None;
    if (in->masked && read_vector(args[3], in->mask, 3, "mask") < 0) return -1;
    if (read_window(self, args[0]) < 0) return -1;
    in->action_out = NULL;
    in->has_last = 0;
    if (self->incremental) {
        in->action_out = contiguous_doubles(args[1], nu, "action");
        if (in->action_out == NULL) return -1;
    } else if (self->inc_limit > 0.0 && args[1] != Py_None) { /* full actions: action = u(k-1) (3,) */
        if (read_vector(args[1], in->last_u, 3, "action") < 0) return -1;
        in->has_last = 1;
    }
    in->past = NULL;
    in->past_rows = 0;
    if (nargs >= 3 && args[2] != Py_None) {
        PyObject *po = args[2];
        if (!PyArray_Check(po) || PyArray_TYPE((PyArrayObject *)po) != NPY_DOUBLE ||
            !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)po) || PyArray_NDIM((PyArrayObject *)po) != 2 ||
            PyArray_DIM((PyArrayObject *)po, 1) != nu || PyArray_DIM((PyArrayObject *)po, 0) > 1000) {
            PyErr_Format(PyExc_TypeError, "past must be a C-contiguous float64 array of shape (d, %d), d <= 1000", nu);
            return -1;
        }
        in->past = (const double *)PyArray_DATA((PyArrayObject *)po);
        in->past_rows = (int)PyArray_DIM((PyArrayObject *)po, 0);
    }
    return 0;
}

/* GPC.step's arguments (y, p, pp, w, action[, past[, mask]]) into `in` and self->wbuf. */
static int parse_step(GPCObject *self, PyObject *const *args, Py_ssize_t nargs, StepInput *in) {
    if (nargs < 5 || nargs > 7) {
        PyErr_SetString(PyExc_TypeError, "step(y, p, pp, w, action[, past[, mask]]) takes 5 to 7 arguments");
        return -1;
    }
    if (GPC_check_ready(self) < 0) return -1;
    if (read_vector(args[0], in->y, 2, "y") < 0 || read_vector(args[1], in->p, 2, "p") < 0 ||
        read_vector(args[2], in->pp, 2, "pp") < 0)
        return -1;
    return parse_inputs(self, args + 3, nargs - 3, in);
}

/* The linearization of the model terms t at y(k): A2 of (7)-(9) at y' = (v0, v1) and the input
 * block Bg (2, nu) of B_c (row-major, row stride 3); with drives lost (fault_aware) their rows of
 * J zeroed in t first, eqs. (4), (6). */
static void linearized_model(const GPCObject *self, const StepInput *in, double v0, double v1, Terms *t,
                             double a2[4], double bg[6]) {
    if (in->masked)
        for (int i = 0; i < 3; i++) t->jq[i][0] *= in->mask[i], t->jq[i][1] *= in->mask[i];
    double f_x[2];
    terms_f(t, v0, v1, f_x);                          /* eq. (5) */
    velocity_matrix_2(t, v0, v1, f_x, self->eps, a2); /* eqs. (7)-(9) */
    if (self->nu == 2) { /* B_c = [0; g(y)], eq. (5) */
        bg[0] = t->g11, bg[1] = t->g12, bg[3] = t->g12, bg[4] = t->g22;
    } else { /* B_c = [0; g J^T]: drive forces beyond gravity compensation, eq. (4) */
        for (int i = 0; i < 3; i++) {
            bg[i] = t->g11 * t->jq[i][0] + t->g12 * t->jq[i][1];
            bg[3 + i] = t->g12 * t->jq[i][0] + t->g22 * t->jq[i][1];
        }
    }
}

/* The box of the bounded GPC on the designed drive forces: -limit - u_g <= v <= limit - u_g at
 * every free move, u_g = distribute(y, 0) the gravity compensation, eq. (6) with F = 0; and
 * du0 = u(k-1) - u_g, the previous command seen from the designed forces (0 without one). */
static void force_box(GPCObject *self, const StepInput *in, const Terms *t, double du0[3]) {
    double ug[3];
    terms_distribute(t, 0.0, 0.0, ug);
    for (int c = 0; c < 3; c++) du0[c] = in->has_last ? in->last_u[c] - ug[c] : 0.0;
    for (int i = 0; i < self->cols && self->bounded; i++) {
        const int c = i % 3;
        self->lb[i] = -self->limit[c] - ug[c];
        self->ub[i] = self->limit[c] - ug[c];
    }
}

/* The designed moves of one step into v: the ZOH model (10) (or (14)), the present state x (4 or 6,
 * predicted with the inputs designed since a delayed reading, in place), then criterion (17)-(19):
 * unbounded by the Riccati recursion; bounded by it too if its moves lie in the box, else (and
 * always with increment or output inequalities) on the stacked system (19) with the prediction
 * (11)-(12) and the QP. 0, or -1 (the step declines). */
static int design_moves(GPCObject *self, const StepInput *in, const Terms *t, const double a2[4],
                        const double bg[6], double *x, double *v) {
    const gpc_problem g = GPC_problem(self);
    double a[16], b[12], ap[36], bp[18];
    if (gpc_discrete_model(&g, a2, bg, a, b) != 0) return -1; /* _gpc_prediction.h */
    gpc_state_model(&g, a, b, ap, bp);
    if (in->past != NULL) present_state(self, ap, bp, in->past, in->past_rows, x);
    if (!self->constrained) return criterion_riccati(self, ap, bp, x, 1, v);
    double du0[3];
    force_box(self, in, t, du0);
    if (self->p == 0 && criterion_riccati(self, ap, bp, x, self->n_u, v) == 0 &&
        qp_inside_box(self->cols, self->lb, self->ub, v)) {
        self->n_active = 0; /* no bound active: the unbounded minimiser is the bounded one */
        return 0;
    }
    const double yf[2] = {x[0], x[1]}, d[2] = {x[2], x[3]}; /* full actions only: x = [y, y'] */
    double *z = self->z;
    if (gpc_markov(&g, a2, bg, d, yf, d, self->scratch, self->freebuf, z, z + (npy_intp)self->n * 2 * self->nu) != 0)
        return -1; /* eqs. (11)-(12) */
    return criterion_bounded(self, self->freebuf, self->wbuf, du0, v);
}

/* Drive forces u (3,) from the designed moves: u(k) = u(k-1) + du(k) (16) for the incremental
 * GPC (into action), then the distribution (6) or gravity compensation plus the drive forces. */
static void drive_forces(const GPCObject *self, const Terms *t, const double designed[3], double action[3],
                         double u[3]) {
    const int nu = self->nu;
    const double *act = designed;
    if (self->incremental) {
        for (int i = 0; i < nu; i++) action[i] = action[i] + designed[i]; /* eq. (16) */
        if (nu == 3) terms_project_range(t, action); /* drop the null-space part of the summed increments */
        act = action;
    }
    if (nu == 2) {
        terms_distribute(t, act[0], act[1], u); /* eq. (6) */
    } else {
        terms_distribute(t, 0.0, 0.0, u); /* eq. (6) with F = 0, plus the designed drive forces */
        for (int i = 0; i < 3; i++) u[i] = u[i] + act[i];
    }
}

/* The step from the reading y(k) and the past positions y(k-1), y(k-2) of its backward
 * differences (in), on the model terms t at y(k): (u (3,) [N], designed (nu,)), or None (the
 * caller runs the reference); u also into u_out. */
static PyObject *run_step(GPCObject *self, StepInput *in, Terms *t, double u_out[3]) {
    const int nu = self->nu;
    const double ts = self->ts;
    /* Backward differences from measured positions only: y'(k), and d2 of (15). */
    const double v0 = (in->y[0] - in->p[0]) / ts, v1 = (in->y[1] - in->p[1]) / ts;
    double d[2] = {v0, v1}, d1[2] = {v0, v1}, yf[2] = {in->y[0], in->y[1]};
    if (self->incremental) {
        d[0] = (v0 - (in->p[0] - in->pp[0]) / ts) / ts;
        d[1] = (v1 - (in->p[1] - in->pp[1]) / ts) / ts;
    }
    double a2[4], bg[6], *v = self->vbuf;
    linearized_model(self, in, v0, v1, t, a2, bg);
    double x[6] = {yf[0], yf[1], d[0], d[1], 0.0, 0.0}; /* X(k) of (10), or of (14): [y, d1, d], eq. (15) */
    if (self->incremental) x[2] = d1[0], x[3] = d1[1], x[4] = d[0], x[5] = d[1];
    if (design_moves(self, in, t, a2, bg, x, v) != 0) Py_RETURN_NONE; /* eqs. (10)-(19) */
    double designed[3] = {v[0], v[1], nu == 3 ? v[2] : 0.0};
    double action[3] = {0.0, 0.0, 0.0}, *u = u_out;
    if (self->incremental) memcpy(action, in->action_out, (size_t)nu * sizeof(double));
    drive_forces(self, t, designed, action, u);
    if (!isfinite(u[0] + u[1] + u[2])) Py_RETURN_NONE;
    if (self->incremental) memcpy(in->action_out, action, (size_t)nu * sizeof(double));
    PyObject *uo = new_vector(u, 3);
    PyObject *dobj = uo != NULL ? new_vector(designed, nu) : NULL;
    if (dobj == NULL) {
        Py_XDECREF(uo);
        return NULL;
    }
    return Py_BuildValue("(NN)", uo, dobj);
}

/* GPC.step(y, p, pp, w, action[, past[, mask]]): one step of controllers.gpc_controller.GPC
 * from given past positions (the state estimate done by the caller).
 *
 * y, p, pp: y(k), y(k-1), y(k-2) (2,) [m] (p = y, pp = p before enough samples) of the reading;
 * w (N, 2) [m]; action: the incremental GPC's u(k-1) (nu,), updated in place; for full actions
 * with increment_limit the last drive command u(k-1) (3,) [N], read only; else None; past: for
 * a reading d samples old, the d inputs designed since (d, nu), oldest first (zeros before the
 * first step), or None (d = 0); mask: 1 for a drive in use, 0 for a failed one (3,), or None
 * (all in use).
 * Returns (u (3,) [N], designed (nu,)), or None (the caller runs the reference). */
static PyObject *GPC_step(GPCObject *self, PyObject *const *args, Py_ssize_t nargs) {
    StepInput in;
    if (parse_step(self, args, nargs, &in) < 0) return NULL;
    Terms t;
    double u[3];
    if (evaluate_terms(self->model, in.y[0], in.y[1], &t) != 0) Py_RETURN_NONE; /* eqs. (2)-(5) */
    return run_step(self, &in, &t, u);
}

/* GPC.control(y, w, action, age[, past[, mask]]): the whole step of controllers.gpc_controller.GPC
 * from the reading y(k) (2,) [m], `age` samples old: the state estimate of controllers.velocity
 * (the kernel keeps the readings, the estimate and the forces applied; the model acceleration
 * under the forces applied over the period before the reading, GPC._virtual_history), then
 * GPC.step on the past positions it gives. w, action, past, mask as in GPC.step.
 * Returns (u, designed); None if the step declines after the estimate (the caller runs the
 * reference on GPC.history() and reports its forces with GPC.applied); False if the model
 * cannot be evaluated at y (nothing changed). */
static PyObject *GPC_control(GPCObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 4 || nargs > 6) {
        PyErr_SetString(PyExc_TypeError, "control(y, w, action, age[, past[, mask]]) takes 4 to 6 arguments");
        return NULL;
    }
    if (GPC_check_ready(self) < 0) return NULL;
    if (!self->estimating) {
        PyErr_SetString(PyExc_RuntimeError, "GPC kernel made without a velocity estimate: use step()");
        return NULL;
    }
    StepInput in;
    const long age = PyLong_AsLong(args[3]);
    if (age == -1 && PyErr_Occurred()) return NULL;
    if (age < 0 || age > EST_MAX_DELAY) {
        PyErr_Format(PyExc_ValueError, "age must be in [0, %d], got %ld", EST_MAX_DELAY, age);
        return NULL;
    }
    PyObject *rest[4] = {args[1], args[2], nargs > 4 ? args[4] : Py_None, nargs > 5 ? args[5] : Py_None};
    if (read_vector(args[0], in.y, 2, "y") < 0 || parse_inputs(self, rest, 4, &in) < 0) return NULL;
    Terms t;
    if (evaluate_terms(self->model, in.y[0], in.y[1], &t) != 0) Py_RETURN_FALSE; /* eqs. (2)-(5) */
    Estimate *e = &self->est;
    const double *applied = est_applied_before(e, (int)age);
    double vd[2], accel[2], u[3];
    if (applied != NULL) { /* eqs. (4)-(5) under the forces of the period before the reading */
        est_difference(e, in.y, vd);
        terms_acceleration(&t, vd[0], vd[1], applied, accel); /* _closed_form.h */
    }
    est_update(e, in.y, applied != NULL ? accel : NULL, self->incremental);
    for (int i = 0; i < 2; i++) {
        in.p[i] = e->n_hist >= 1 ? e->hist[0][i] : in.y[i];
        in.pp[i] = e->n_hist >= 2 ? e->hist[1][i] : in.p[i];
    }
    PyObject *out = run_step(self, &in, &t, u);
    if (out != NULL && out != Py_None) est_record(e, u);
    return out;
}

/* GPC.applied(u): the drive forces (3,) [N] of a step the reference ran (after control() declined). */
static PyObject *GPC_applied(GPCObject *self, PyObject *arg) {
    double u[3];
    if (read_vector(arg, u, 3, "u") < 0) return NULL;
    est_record(&self->est, u);
    Py_RETURN_NONE;
}

/* GPC.history(): the past positions [p1, p2] (each (2,)) of the last reading's backward
 * differences, as many as readings before it (at most 2), as a list. */
static PyObject *GPC_history(GPCObject *self, PyObject *unused) {
    (void)unused;
    PyObject *out = PyList_New(self->est.n_hist);
    for (Py_ssize_t i = 0; out != NULL && i < self->est.n_hist; i++) {
        PyObject *p = new_vector(self->est.hist[i], 2);
        if (p == NULL) {
            Py_CLEAR(out);
            break;
        }
        PyList_SET_ITEM(out, i, p);
    }
    return out;
}

static PyMethodDef GPC_methods[] = {
    {"step", (PyCFunction)(void (*)(void))GPC_step, METH_FASTCALL,
     "step(y, p, pp, w, action[, past[, mask]]) -> (u (3,), designed (nu,)) or None: one fast GPC step."},
    {"control", (PyCFunction)(void (*)(void))GPC_control, METH_FASTCALL,
     "control(y, w, action, age[, past[, mask]]) -> (u (3,), designed (nu,)), None or False: the state "
     "estimate and the step."},
    {"applied", (PyCFunction)GPC_applied, METH_O, "applied(u): the forces (3,) of a step the reference ran."},
    {"history", (PyCFunction)GPC_history, METH_NOARGS,
     "history() -> list of the past positions (2,) of the last reading's backward differences."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject GPCType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.controllers._kernels.GPC",
    .tp_doc = PyDoc_STR("GPC(model, n, n_o, n_u, nu, incremental, ts, eps, coef, qy, qu[, tail, limit, "
                        "increment_limit, output_bounds, velocity, gain, force_limit]): one step of "
                        "controllers.gpc_controller.GPC, compiled (coef: SecondOrderPredictor.coefficients, "
                        "qy (rows of the outputs past N_o), qu (N_u nu), tail (0 hold, 1 zero), limit (3,) [N] or None: "
                        "drive forces bounded inside the optimisation, increment_limit [N] (0: none), "
                        "output_bounds ((2, 2) [m]) or None; velocity: the index of the state estimate in "
                        "controllers.velocity.ESTIMATES (-1: none, step() only), gain: the observer's L (2,), "
                        "force_limit: the drive limits (3,) [N] the applied forces are clipped to)."),
    .tp_basicsize = sizeof(GPCObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)GPC_init,
    .tp_dealloc = (destructor)GPC_dealloc,
    .tp_methods = GPC_methods,
};

