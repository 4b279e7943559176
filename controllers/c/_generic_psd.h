/* The PSD of controllers.psd on a compiled generic model (GenericPSD): the drive references from the
 * loop closure at the reference position (psd.DriveReference), the PSD law per drive in the order
 * of PSD.control_with_offset, with the gravity compensation (6) at the measured position
 * (GravityCompensated) or the inverse dynamics of the reference as the feedforward
 * (controllers.psd_ff). Part of sliding_star.controllers._generic_kernels: included once by
 * _generic_kernels.c, after _generic_control.h. */
#ifndef SLIDING_STAR_GENERIC_PSD_H
#define SLIDING_STAR_GENERIC_PSD_H

typedef struct {
    PyObject_HEAD
    MjcfModel *model;
    PyObject *state_obj; /* float64 (3 nd + 1,): D (nd), I (nd), e(k-1) (nd), "e(k-1) known" flag */
    double *state, *last_s;
    double kp[EST_MAX_INPUTS], ki[EST_MAX_INPUTS], kd[EST_MAX_INPUTS], limit[EST_MAX_INPUTS];
    double ts, alpha;
    int clamp, nd, k, has_last, ready;
} GenericPSDObject;

static void GenericPSD_dealloc(GenericPSDObject *self) {
    Py_XDECREF(self->model);
    Py_XDECREF(self->state_obj);
    PyMem_Free(self->last_s);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* GenericPSD(model, kp, ki, kd, ts, alpha, limit, anti_windup, state): gains and limits (nd,) each. */
static int GenericPSD_init(GenericPSDObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"model", "kp", "ki", "kd", "ts", "alpha", "limit", "anti_windup", "state", NULL};
    PyObject *model, *kp, *ki, *kd, *limit, *state;
    self->ready = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!OOOddOpO", kwlist, MjcfModelType, &model, &kp, &ki, &kd, &self->ts,
                                     &self->alpha, &limit, &self->clamp, &state))
        return -1;
    MjcfModel *o = (MjcfModel *)model;
    if (o->pool == NULL || o->nu > EST_MAX_INPUTS) {
        PyErr_SetString(PyExc_ValueError, "GenericPSD: the compiled model is not initialised or has too many drives");
        return -1;
    }
    const int nd = self->nd = o->nu;
    self->k = o->k;
    if (read_vector(kp, self->kp, nd, "kp") < 0 || read_vector(ki, self->ki, nd, "ki") < 0 ||
        read_vector(kd, self->kd, nd, "kd") < 0 || read_vector(limit, self->limit, nd, "limit") < 0)
        return -1;
    self->state = contiguous_doubles(state, 3 * nd + 1, "state");
    if (self->state == NULL) return -1;
    PyMem_Free(self->last_s);
    if ((self->last_s = PyMem_Calloc((size_t)o->nv, sizeof(double))) == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    Py_INCREF(model);
    Py_XSETREF(self->model, o);
    Py_INCREF(state);
    Py_XSETREF(self->state_obj, state);
    self->has_last = 0;
    self->ready = 1;
    return 0;
}

/* The drive references q_ref (nd,) of the platform position w (k,): the drive coordinates of the
 * loops closed at w, started at the last reference's configuration (psd.DriveReference): 0 or -1. */
static int drive_reference(GenericPSDObject *self, const double *w, double *q_ref) {
    MjcfModel *o = self->model;
    const int slot = closed_point(o, w, self->has_last ? self->last_s : NULL);
    if (slot < 0) return -1;
    memcpy(self->last_s, o->pool[slot].s, (size_t)o->nv * sizeof(double));
    self->has_last = 1;
    for (int c = 0; c < self->nd; c++) q_ref[c] = o->pool[slot].s[o->drive[c]];
    return 0;
}

/* The PSD law (PSD.control_with_offset, backward difference) on q_ref from the encoders q, plus
 * the offset (nd,) (NULL: none) inside the saturation, into u; the state in place. */
static void generic_psd_law(GenericPSDObject *self, const double *q, const double *q_ref, const double *offset,
                            double *u) {
    const int nd = self->nd;
    double *d = self->state, *integ = self->state + nd, *e_prev = self->state + 2 * nd;
    const int known = self->state[3 * nd] != 0.0;
    for (int i = 0; i < nd; i++) {
        const double ei = q_ref[i] - q[i], epi = known ? e_prev[i] : ei;
        const double de = (ei - epi) / self->ts; /* backward difference */
        const double di = self->alpha * d[i] + (1.0 - self->alpha) * self->kd[i] * de; /* filtered D */
        double i_new = integ[i] + self->ki[i] * self->ts * ei;
        const double base = (offset != NULL ? offset[i] : 0.0) + self->kp[i] * ei;
        double ui = base + i_new + di;
        if (self->clamp && fabs(ui) > self->limit[i] && ((ui > 0.0) - (ui < 0.0)) == ((ei > 0.0) - (ei < 0.0))) {
            i_new = integ[i]; /* clamping: hold the integrator where it would push a saturated output further out */
            ui = base + i_new + di;
        }
        d[i] = di, integ[i] = i_new, e_prev[i] = ei;
        u[i] = isnan(ui) ? ui : fmin(fmax(ui, -self->limit[i]), self->limit[i]);
    }
    self->state[3 * nd] = 1.0;
}

/* The minimum-norm drive inputs (nd,) for the resultant F (k,) at the point p, eq. (6):
 * J (J^T J)^-1 (F - F_g); 0 or -1 (singular). */
static int point_distribute(const MjcfModel *o, const Point *p, const double *force, double *u) {
    const int k = o->k, nd = o->nu;
    double jac[EST_MAX_INPUTS * EST_MAX_N] = {0.0}, rhs[EST_MAX_N]; /* rows beyond nd: never read */
    for (int c = 0; c < nd; c++)
        for (int a = 0; a < k; a++) jac[c * k + a] = p->drive_map[a * nd + c];
    for (int a = 0; a < k; a++) rhs[a] = force[a] - p->gravity[a];
    if (solve_normal(k, nd, jac, 1, rhs) < 0) return -1;
    times_jacobian(k, nd, jac, rhs, u);
    return 0;
}

/* The vector (n,) of a float64 array of shape (n,), finite, into out: 0, or -1 (no error set). */
static int finite_input(PyObject *obj, double *out, int n) {
    if (!PyArray_Check(obj) || PyArray_TYPE((PyArrayObject *)obj) != NPY_DOUBLE ||
        PyArray_NDIM((PyArrayObject *)obj) != 1 || PyArray_DIM((PyArrayObject *)obj, 0) != n)
        return -1;
    const char *base = PyArray_BYTES((PyArrayObject *)obj);
    for (int i = 0; i < n; i++) {
        out[i] = *(const double *)(base + i * PyArray_STRIDE((PyArrayObject *)obj, 0));
        if (!isfinite(out[i])) return -1;
    }
    return 0;
}

/* The forces u (nd,) as a new array, or None (the state restored from kept) if one is not finite. */
static PyObject *psd_result(GenericPSDObject *self, const double *u, const double *kept) {
    double total = 0.0;
    for (int c = 0; c < self->nd; c++) total += u[c];
    if (!isfinite(total)) {
        memcpy(self->state, kept, (size_t)(3 * self->nd + 1) * sizeof(double));
        Py_RETURN_NONE;
    }
    return new_vector(u, self->nd);
}

/* GenericPSD.control(q, w[, y]): PSD.control on the kernel from the encoders q (nd,) and the window
 * positions w (N, k) (w(k+1) its first row); with y (k,) the gravity compensation distribute(y, 0)
 * (6) at the measured position added (GravityCompensated). Drive inputs (nd,), or None where the
 * input is not finite arrays of those shapes, the loops do not close or the inputs are not
 * finite: the state is then untouched and the reference decides. */
static PyObject *GenericPSD_control(GenericPSDObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 2 || nargs > 3) {
        PyErr_SetString(PyExc_TypeError, "control(q, w[, y]) takes 2 or 3 arguments");
        return NULL;
    }
    const int nd = self->nd, k = self->k;
    double q[EST_MAX_INPUTS], w[EST_MAX_N], y[EST_MAX_N], q_ref[EST_MAX_INPUTS], u[EST_MAX_INPUTS];
    double ug[EST_MAX_INPUTS], kept[3 * EST_MAX_INPUTS + 1], zero[EST_MAX_N] = {0.0};
    PyArrayObject *wa = (PyArrayObject *)args[1];
    if (!self->ready || finite_input(args[0], q, nd) < 0 || !PyArray_Check(args[1]) || PyArray_TYPE(wa) != NPY_DOUBLE ||
        PyArray_NDIM(wa) != 2 || PyArray_DIM(wa, 0) < 1 || PyArray_DIM(wa, 1) != k)
        Py_RETURN_NONE;
    for (int i = 0; i < k; i++) {
        w[i] = *(const double *)(PyArray_BYTES(wa) + i * PyArray_STRIDE(wa, 1));
        if (!isfinite(w[i])) Py_RETURN_NONE;
    }
    if (nargs == 3 && finite_input(args[2], y, k) < 0) Py_RETURN_NONE;
    if (drive_reference(self, w, q_ref) < 0) Py_RETURN_NONE; /* first, as the wrapper asks the PSD first */
    if (nargs == 3) { /* eq. (6) with F = 0 at the measured y (the loops closed there as model.distribute closes them) */
        MjcfModel *o = self->model;
        const int slot = closed_point(o, y, NULL);
        if (slot < 0 || point_distribute(o, &o->pool[slot], zero, ug) < 0) Py_RETURN_NONE;
    }
    memcpy(kept, self->state, (size_t)(3 * nd + 1) * sizeof(double));
    generic_psd_law(self, q, q_ref, NULL, u);
    if (nargs == 3)
        for (int c = 0; c < nd; c++) u[c] = u[c] + ug[c];
    return psd_result(self, u, kept);
}

/* GenericPSD.step_feedforward(q, w0, v0, a0, w1, v1, a1): controllers.psd_ff on the kernel: the
 * inverse dynamics (5)-(6) of the reference at the middle of the period (the means of samples k
 * and k+1, (k,) each) as the offset of the PSD law on the drive references of w0. Drive inputs
 * (nd,), or None (the state then untouched: the reference decides). */
static PyObject *GenericPSD_step_feedforward(GenericPSDObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "step_feedforward(q, w0, v0, a0, w1, v1, a1) takes 7 arguments");
        return NULL;
    }
    MjcfModel *o = self->model;
    const int nd = self->nd, k = self->k;
    double q[EST_MAX_INPUTS], ref[6][EST_MAX_N], mid[3][EST_MAX_N], q_ref[EST_MAX_INPUTS], u[EST_MAX_INPUTS];
    double u_ff[EST_MAX_INPUTS], kept[3 * EST_MAX_INPUTS + 1], g[EST_MAX_N * EST_MAX_N], f[EST_MAX_N], force[EST_MAX_N];
    if (!self->ready || finite_input(args[0], q, nd) < 0) Py_RETURN_NONE;
    for (int i = 0; i < 6; i++)
        if (finite_input(args[1 + i], ref[i], k) < 0) Py_RETURN_NONE;
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < k; c++) mid[i][c] = 0.5 * (ref[i][c] + ref[3 + i][c]);
    const int slot = closed_point(o, mid[0], NULL); /* the model at w (model.at(w, [w'])) */
    if (slot < 0 || small_inverse(o, o->pool[slot].reduced_mass, g) < 0) Py_RETURN_NONE;
    const Point *p = &o->pool[slot];
    point_drift(o, p, g, mid[1], f); /* f(w, w'), eq. (5) */
    for (int a = 0; a < k; a++) { /* F = R^T M R (w'' - f), eq. (5) */
        double s = 0.0;
        for (int c = 0; c < k; c++) s += p->reduced_mass[a * k + c] * (mid[2][c] - f[c]);
        force[a] = s;
    }
    if (point_distribute(o, p, force, u_ff) < 0 || drive_reference(self, ref[0], q_ref) < 0) Py_RETURN_NONE; /* (6) */
    memcpy(kept, self->state, (size_t)(3 * nd + 1) * sizeof(double));
    generic_psd_law(self, q, q_ref, u_ff, u);
    return psd_result(self, u, kept);
}

MJ_GUARDED(guarded_GenericPSD_control, GenericPSD_control)
MJ_GUARDED(guarded_GenericPSD_step_feedforward, GenericPSD_step_feedforward)

static PyMethodDef GenericPSD_methods[] = {
    {"control", (PyCFunction)(void (*)(void))guarded_GenericPSD_control, METH_FASTCALL,
     "control(q, w[, y]) -> ndarray (nd,) or None: PSD.control on the kernel, with y the gravity compensation "
     "at y added."},
    {"step_feedforward", (PyCFunction)(void (*)(void))guarded_GenericPSD_step_feedforward, METH_FASTCALL,
     "step_feedforward(q, w0, v0, a0, w1, v1, a1) -> ndarray (nd,) or None: one step of controllers.psd_ff."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject GenericPSDType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.controllers._generic_kernels.GenericPSD",
    .tp_doc = PyDoc_STR("GenericPSD(model, kp, ki, kd, ts, alpha, limit, anti_windup, state): the PSD law of "
                        "controllers.psd on a compiled generic model (gains, limits (nd,) each; it updates the "
                        "state array (3 nd + 1,) in place)."),
    .tp_basicsize = sizeof(GenericPSDObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)GenericPSD_init,
    .tp_dealloc = (destructor)GenericPSD_dealloc,
    .tp_methods = GenericPSD_methods,
};

#endif
