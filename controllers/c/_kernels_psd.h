/* The PSD law of controllers.psd (PSD).
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */
/* =================================================================================== PSD */
typedef struct {
    PyObject_HEAD
    ModelObject *model;
    PyObject *state_obj; /* float64 (10,): D (3), I (3), e(k-1) (3), "e(k-1) known" flag */
    double *state;
    double kp, ki, kd, ts, alpha, limit[3];
    int clamp;
} PSDObject;

static int PSD_init(PSDObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"model", "kp", "ki", "kd", "ts", "alpha", "limit", "anti_windup", "state", NULL};
    PyObject *model, *limit, *state;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!dddddOpO", kwlist, &ModelType, &model, &self->kp, &self->ki,
                                     &self->kd, &self->ts, &self->alpha, &limit, &self->clamp, &state))
        return -1;
    if (parse_doubles(limit, self->limit, 3, "limit (3 forces)") < 0) return -1;
    self->state = contiguous_doubles(state, 10, "state");
    if (self->state == NULL) return -1;
    Py_INCREF(model);
    Py_XSETREF(self->model, (ModelObject *)model);
    Py_INCREF(state);
    Py_XSETREF(self->state_obj, state);
    return 0;
}

static void PSD_dealloc(PSDObject *self) {
    Py_XDECREF(self->model);
    Py_XDECREF(self->state_obj);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static double sign(double v) { return (double)((v > 0.0) - (v < 0.0)); }

/* n finite doubles of a float64 array of shape (n,) (any stride) into out: 0, or -1 for anything
 * else (no error set). */
static int finite_vector(PyObject *obj, double *out, int n) {
    if (!PyArray_Check(obj)) return -1;
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != n) return -1;
    const char *base = PyArray_BYTES(a);
    for (int i = 0; i < n; i++) {
        out[i] = *(const double *)(base + i * PyArray_STRIDE(a, 0));
        if (!isfinite(out[i])) return -1;
    }
    return 0;
}

/* The PSD law on the drive references q_ref (3,) [m] from the encoders q (3,), plus the offset
 * (3,) [N] (a feedforward; NULL: none) inside the saturation, into u (3,). The state is updated in place. */
static void psd_law(PSDObject *self, const double q[3], const double q_ref[3], const double *offset, double u[3]) {
    double *d = self->state, *integ = self->state + 3, *e_prev = self->state + 6;
    const int known = self->state[9] != 0.0;
    for (int i = 0; i < 3; i++) {
        const double ei = q_ref[i] - q[i];
        const double epi = known ? e_prev[i] : ei;
        const double di = self->alpha * d[i] + (1.0 - self->alpha) * self->kd * (ei - epi) / self->ts; /* filtered D */
        double i_new = integ[i] + self->ki * self->ts * ei;
        const double base = offset != NULL ? offset[i] + self->kp * ei : self->kp * ei;
        double ui = base + i_new + di;
        /* Clamping: hold the integrator where it would push a saturated output further out. */
        if (self->clamp && fabs(ui) > self->limit[i] && sign(ui) == sign(ei)) {
            i_new = integ[i];
            ui = base + i_new + di;
        }
        d[i] = di;
        integ[i] = i_new;
        e_prev[i] = ei;
        const double lim = self->limit[i];
        u[i] = fmin(fmax(ui, -lim), lim);
        if (isnan(ui)) u[i] = ui;
    }
    self->state[9] = 1.0;
}

/* PSD.step(q, wx, wz): drive forces (3,) [N] from encoders q and the reference w(k+1), or None
 * if w(k+1) is out of reach (the state is then untouched). The state is updated in place. */
static PyObject *PSD_step(PSDObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "step(q, wx, wz) takes 3 arguments");
        return NULL;
    }
    double q[3], q_ref[3], u[3];
    if (read_vector(args[0], q, 3, "drive positions q") < 0) return NULL;
    const double wx = PyFloat_AsDouble(args[1]), wz = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) return NULL;
    if (inverse_kinematics(self->model, wx, wz, q_ref) != 0) Py_RETURN_NONE;
    psd_law(self, q, q_ref, NULL, u);
    return new_vector(u, 3); /* NaN only if a gain or the state is NaN: the caller checks */
}

/* PSD.step_feedforward(q, w0, v0, a0, w1, v1, a1): the PSD with model feedforward of
 * controllers.psd_ff (PSDFeedforward.control): the inverse dynamics (5)-(6) of the reference
 * at the middle of the period, (w, w', w'') = the means of samples k (w0, v0, a0) and k+1 (w1, v1,
 * a1) (2,) each, as the offset of the PSD law on the drive references IK(w0). Drive forces (3,)
 * [N], or None (encoders that are not 3 finite numbers, a point out of reach, a non-finite
 * feedforward or force: the state is then untouched and the reference decides). */
static PyObject *PSD_step_feedforward(PSDObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "step_feedforward(q, w0, v0, a0, w1, v1, a1) takes 7 arguments");
        return NULL;
    }
    double q[3], ref[6][2], mid[3][2], q_ref[3], u_ff[3], u[3], kept[10];
    if (finite_vector(args[0], q, 3) < 0) Py_RETURN_NONE;
    for (int i = 0; i < 6; i++)
        if (read_vector(args[1 + i], ref[i], 2, "reference sample") < 0) {
            PyErr_Clear();
            Py_RETURN_NONE;
        }
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < 2; c++) mid[i][c] = 0.5 * (ref[i][c] + ref[3 + i][c]);
    Terms t;
    if (evaluate_terms(self->model, mid[0][0], mid[0][1], &t) != 0) Py_RETURN_NONE; /* eqs. (2)-(5) */
    double h[2];
    terms_velocity_term(&t, mid[1][0], mid[1][1], h); /* h = R^T (g0 - M R' y') - J^T B J y' at w', eq. (3) */
    const double h0 = h[0], h1 = h[1];
    const double a0 = mid[2][0], a1 = mid[2][1];
    const double f0 = t.m11 * a0 + t.m12 * a1 - h0, f1 = t.m12 * a0 + t.m22 * a1 - h1; /* F = g^-1 (w'' - f), (5) */
    terms_distribute(&t, f0, f1, u_ff); /* eq. (6), gravity included */
    if (!isfinite(u_ff[0] + u_ff[1] + u_ff[2])) Py_RETURN_NONE;
    if (inverse_kinematics(self->model, ref[0][0], ref[0][1], q_ref) != 0) Py_RETURN_NONE;
    memcpy(kept, self->state, sizeof(kept));
    psd_law(self, q, q_ref, u_ff, u);
    if (!isfinite(u[0] + u[1] + u[2])) {
        memcpy(self->state, kept, sizeof(kept));
        Py_RETURN_NONE;
    }
    return new_vector(u, 3);
}

/* PSD.control(q, w[, y]): PSD.control on the kernel from the encoders q (3,) and the window
 * positions w (N, 2) (w(k+1) its first row); with y (2,) the gravity compensation
 * distribute(y, 0) (6) at the measured position added (GravityCompensated). Drive forces (3,)
 * [N], or None where the input is not finite arrays of those shapes, a point is out of reach or
 * the forces are not finite: the state is then untouched and the reference decides. */
static PyObject *PSD_control(PSDObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 2 || nargs > 3) {
        PyErr_SetString(PyExc_TypeError, "control(q, w[, y]) takes 2 or 3 arguments");
        return NULL;
    }
    double q[3], w[2], y[2], q_ref[3], u[3], ug[3] = {0.0, 0.0, 0.0}, kept[10];
    PyArrayObject *wa = (PyArrayObject *)args[1];
    if (finite_vector(args[0], q, 3) < 0 || !PyArray_Check(args[1]) || PyArray_TYPE(wa) != NPY_DOUBLE ||
        PyArray_NDIM(wa) != 2 || PyArray_DIM(wa, 0) < 1 || PyArray_DIM(wa, 1) != 2)
        Py_RETURN_NONE;
    w[0] = *(const double *)PyArray_BYTES(wa);
    w[1] = *(const double *)(PyArray_BYTES(wa) + PyArray_STRIDE(wa, 1));
    if (!isfinite(w[0]) || !isfinite(w[1]) || inverse_kinematics(self->model, w[0], w[1], q_ref) != 0)
        Py_RETURN_NONE;
    if (nargs == 3) { /* eq. (6) with F = 0 at the measured y */
        Terms t;
        if (finite_vector(args[2], y, 2) < 0 || evaluate_terms(self->model, y[0], y[1], &t) != 0) Py_RETURN_NONE;
        terms_distribute(&t, 0.0, 0.0, ug);
    }
    memcpy(kept, self->state, sizeof(kept));
    psd_law(self, q, q_ref, NULL, u);
    if (nargs == 3)
        for (int i = 0; i < 3; i++) u[i] = u[i] + ug[i];
    if (!isfinite(u[0] + u[1] + u[2])) {
        memcpy(self->state, kept, sizeof(kept));
        Py_RETURN_NONE;
    }
    return new_vector(u, 3);
}

static PyMethodDef PSD_methods[] = {
    {"step", (PyCFunction)(void (*)(void))PSD_step, METH_FASTCALL,
     "step(q, wx, wz) -> ndarray (3,) [N] or None: one PSD step (controllers.psd)."},
    {"control", (PyCFunction)(void (*)(void))PSD_control, METH_FASTCALL,
     "control(q, w[, y]) -> ndarray (3,) [N] or None: PSD.control on the kernel (w: the window positions "
     "(N, 2)), with y the gravity compensation at y added."},
    {"step_feedforward", (PyCFunction)(void (*)(void))PSD_step_feedforward, METH_FASTCALL,
     "step_feedforward(q, w0, v0, a0, w1, v1, a1) -> ndarray (3,) [N] or None: one step of the PSD with "
     "model feedforward (controllers.psd_ff)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject PSDType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.controllers._kernels.PSD",
    .tp_doc = PyDoc_STR("PSD(model, kp, ki, kd, ts, alpha, limit, anti_windup, state): the PSD law of "
                        "controllers.psd, compiled; it updates the state array (10,) in place."),
    .tp_basicsize = sizeof(PSDObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)PSD_init,
    .tp_dealloc = (destructor)PSD_dealloc,
    .tp_methods = PSD_methods,
};

