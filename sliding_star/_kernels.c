/*
 * sliding_star._kernels: the compiled implementations of the robot model, the platform sensor,
 * the PSD and the GPC step.
 *
 * Each kernel computes, in closed form and on fixed structures, what a readable reference in
 * the Python package computes with numpy and SciPy:
 *
 *   Model.evaluate / gravity / inverse_kinematics <- sliding_star.model.RobotModel (eqs. (1)-(6))
 *   ForwardKinematics                             <- sliding_star.kinematics.forward_kinematics
 *   PSD.step                                      <- controllers.psd.PSD (backend "reference")
 *   GPC.step                                      <- controllers.gpc_controller.GPC (backend
 *                                                    "reference"): the difference linearization
 *                                                    (7)-(9), the prediction (10)-(12), (14) by the
 *                                                    series of controllers.predictor, the delayed
 *                                                    state (controllers.delay), the stacked QR of
 *                                                    (19) and the distribution (6)
 *
 * tests/test_kernels.py compares each kernel with its reference (1e-12 relative per
 * evaluation) and tests/test_fast_path.py the compiled controllers with the reference ones in
 * closed loops (1e-9). A kernel never raises for a numerical reason: it returns None where it
 * cannot give the reference's answer (a point out of reach, a non-finite value, the series
 * radius of the closed-form prediction exceeded, a possibly rank-deficient stacked system), and
 * the caller then runs the reference, which produces the same result or the error.
 * Every constructor takes plain numbers and arrays (the robot's geometry and inertias, the
 * controller's horizons, weights and series coefficients); no Python object's state is read.
 *
 * LAPACK's dgeqrf is the one SciPy ships, taken from scipy.linalg.cython_lapack at import (the
 * module's only static state: a function pointer, set once): no library is linked at build time.
 * Units and shapes are those of the Python references.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <string.h>
#include <time.h>

/* ------------------------------------------------------------------------------- LAPACK */
typedef void (*geqrf_t)(int *m, int *n, double *a, int *lda, double *tau, double *work, int *lwork, int *info);
static geqrf_t dgeqrf_ = NULL;

static void *lapack_function(PyObject *capi, const char *name) {
    PyObject *cap = PyDict_GetItemString(capi, name); /* borrowed */
    if (cap == NULL) {
        PyErr_Format(PyExc_ImportError, "scipy.linalg.cython_lapack has no %s", name);
        return NULL;
    }
    return PyCapsule_GetPointer(cap, PyCapsule_GetName(cap));
}

static int load_lapack(void) {
    PyObject *mod = PyImport_ImportModule("scipy.linalg.cython_lapack");
    if (mod == NULL) return -1;
    PyObject *capi = PyObject_GetAttrString(mod, "__pyx_capi__");
    Py_DECREF(mod);
    if (capi == NULL) return -1;
    dgeqrf_ = (geqrf_t)lapack_function(capi, "dgeqrf");
    Py_DECREF(capi);
    return dgeqrf_ != NULL ? 0 : -1;
}

/* ------------------------------------------------------------------------ array helpers */
/* Read n doubles from a 1-D float64 array of any stride (or any object numpy converts). */
static int read_vector(PyObject *obj, double *out, npy_intp n, const char *what) {
    if (PyArray_Check(obj)) {
        PyArrayObject *a = (PyArrayObject *)obj;
        if (PyArray_TYPE(a) == NPY_DOUBLE && PyArray_NDIM(a) == 1 && PyArray_DIM(a, 0) == n) {
            const char *p = PyArray_BYTES(a);
            npy_intp s = PyArray_STRIDE(a, 0);
            for (npy_intp i = 0; i < n; i++) out[i] = *(const double *)(p + i * s);
            return 0;
        }
    }
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, 1, 1, NPY_ARRAY_CARRAY_RO);
    if (a == NULL) return -1;
    if (PyArray_DIM(a, 0) != n) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd elements, got %zd", what, (Py_ssize_t)n,
                     (Py_ssize_t)PyArray_DIM(a, 0));
        Py_DECREF(a);
        return -1;
    }
    memcpy(out, PyArray_DATA(a), (size_t)n * sizeof(double));
    Py_DECREF(a);
    return 0;
}

/* Read n doubles from any array-like of n numbers (any shape, e.g. (3, 2) row-major). */
static int read_flat(PyObject *obj, double *out, npy_intp n, const char *what) {
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, 0, 2, NPY_ARRAY_CARRAY_RO);
    if (a == NULL) return -1;
    if (PyArray_SIZE(a) != n) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd numbers, got %zd", what, (Py_ssize_t)n,
                     (Py_ssize_t)PyArray_SIZE(a));
        Py_DECREF(a);
        return -1;
    }
    memcpy(out, PyArray_DATA(a), (size_t)n * sizeof(double));
    Py_DECREF(a);
    return 0;
}

/* A C-contiguous float64 array with exactly `size` elements, or NULL with an error set. */
static double *contiguous_doubles(PyObject *obj, npy_intp size, const char *what) {
    if (!PyArray_Check(obj) || PyArray_TYPE((PyArrayObject *)obj) != NPY_DOUBLE ||
        !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) || PyArray_SIZE((PyArrayObject *)obj) != size) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 array of %zd elements", what,
                     (Py_ssize_t)size);
        return NULL;
    }
    return (double *)PyArray_DATA((PyArrayObject *)obj);
}

static PyObject *new_vector(const double *v, npy_intp n) {
    PyObject *a = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (a != NULL) memcpy(PyArray_DATA((PyArrayObject *)a), v, (size_t)n * sizeof(double));
    return a;
}

static int parse_doubles(PyObject *seq, double *out, Py_ssize_t n, const char *what) {
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL) return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd numbers", what, n);
        Py_DECREF(fast);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

/* ================================================================================= Model */
/* Per leg: guide point p0 (x, z), guide direction e (x, z), arm length L, arm com (r_x, r_z),
 * m_arm, M_qq, M_phiphi, gravity on the drive coordinate g_q (RobotModel's attributes). */
typedef struct {
    double p0x, p0z, ex, ez, length, rx, rz, m_a, m_qq, m_pp, gq;
} LegConst;

typedef struct {
    PyObject_HEAD
    LegConst leg[3];
    double mp0, mp1, gp0, gp1, grav_x, grav_z; /* platform inertia, its weight, gravity */
} ModelObject;

/* The model terms at one platform position y (Model.evaluate). */
typedef struct {
    double q[3], jq[3][2], jphi[3][2], kv[3][2];
    double m11, m12, m22; /* R^T M R, eq. (3) */
    double g11, g12, g22; /* g(y) = (R^T M R)^-1, eq. (5) */
    double fg0, fg1;      /* F_g, eq. (4) */
} Terms;

/* Closed-form inverse kinematics of one leg: y - p0 = a e + b n (n = perp(e)), q = a + root,
 * root = sqrt(L^2 - b^2) (kinematics.leg_state); 0, or -1 if the arm cannot reach (x, z). */
static int leg_ik(const LegConst *c, double x, double z, double *a, double *b, double *root) {
    const double relx = x - c->p0x, relz = z - c->p0z;
    *a = relx * c->ex + relz * c->ez;
    *b = -relx * c->ez + relz * c->ex;
    const double disc = c->length * c->length - *b * *b;
    if (!(disc > 0.0)) return -1;
    *root = sqrt(disc);
    return 0;
}

/* The model terms at y = (x, z) in one pass over the legs: 0, or 1 + the index of the leg that
 * cannot reach (x, z). */
static int evaluate_terms(const ModelObject *mo, double x, double z, Terms *t) {
    double m11 = 0.0, m12 = 0.0, m22 = 0.0, fg0 = 0.0, fg1 = 0.0;
    const double grav_x = mo->grav_x, grav_z = mo->grav_z;
    for (int i = 0; i < 3; i++) {
        const LegConst *c = &mo->leg[i];
        const double ex = c->ex, ez = c->ez, length = c->length, m_a = c->m_a, m_qq = c->m_qq, m_pp = c->m_pp;
        double a, b, root;
        if (leg_ik(c, x, z, &a, &b, &root) != 0) return i + 1;
        t->q[i] = a + root;
        const double ux = (-root * ex - b * ez) / length;
        const double uz = (-root * ez + b * ex) / length;
        const double upx = -uz, upz = ux; /* u_perp */
        const double ue = ux * ex + uz * ez;
        const double upe = upx * ex + upz * ez;
        /* Rows of R, eq. (2): dq/dy = u / (u.e), dphi/dy = (u_perp - (u_perp.e) dq/dy) / L. */
        const double jqx = ux / ue, jqz = uz / ue;
        const double jpx = (upx - upe * jqx) / length, jpz = (upz - upe * jqz) / length;
        /* Arm com offset r and w = dr/dphi; M_q,phi = m_a e.w, eq. (1). */
        const double rpx = c->rx * ux + c->rz * upx, rpz = c->rx * uz + c->rz * upz;
        const double wx = c->rx * upx - c->rz * ux, wz = c->rx * upz - c->rz * uz;
        const double m_qp = m_a * (ex * wx + ez * wz);
        /* R^T M R, eq. (3). */
        m11 += m_qq * jqx * jqx + 2.0 * m_qp * jqx * jpx + m_pp * jpx * jpx;
        m12 += m_qq * jqx * jqz + m_qp * (jqx * jpz + jpx * jqz) + m_pp * jpx * jpz;
        m22 += m_qq * jqz * jqz + 2.0 * m_qp * jqz * jpz + m_pp * jpz * jpz;
        /* R^T (g0 - M R' y') per leg is phi'^2 times a fixed vector kv, eq. (3). */
        const double qdd = length / ue;
        const double pdd = -upe / ue;
        const double cq = m_a * (ex * rpx + ez * rpz) - (m_qq * qdd + m_qp * pdd);
        const double cp = -(m_qp * qdd + m_pp * pdd);
        t->kv[i][0] = jqx * cq + jpx * cp;
        t->kv[i][1] = jqz * cq + jpz * cp;
        /* F_g = R^T g_r, eq. (4). */
        const double ga = m_a * (wx * grav_x + wz * grav_z);
        fg0 += jqx * c->gq + jpx * ga;
        fg1 += jqz * c->gq + jpz * ga;
        t->jq[i][0] = jqx;
        t->jq[i][1] = jqz;
        t->jphi[i][0] = jpx;
        t->jphi[i][1] = jpz;
    }
    m11 += mo->mp0;
    m22 += mo->mp1;
    const double det = m11 * m22 - m12 * m12;
    t->m11 = m11;
    t->m12 = m12;
    t->m22 = m22;
    t->g11 = m22 / det;
    t->g12 = -m12 / det;
    t->g22 = m11 / det;
    t->fg0 = fg0 + mo->gp0;
    t->fg1 = fg1 + mo->gp1;
    return 0;
}

/* f(y, y') of (5) at y' = (v0, v1): g(y) R^T (g0 - M R' y'). */
static void terms_f(const Terms *t, double v0, double v1, double out[2]) {
    double h0 = 0.0, h1 = 0.0;
    for (int i = 0; i < 3; i++) {
        double p = t->jphi[i][0] * v0 + t->jphi[i][1] * v1;
        p *= p;
        h0 += t->kv[i][0] * p;
        h1 += t->kv[i][1] * p;
    }
    out[0] = t->g11 * h0 + t->g12 * h1;
    out[1] = t->g12 * h0 + t->g22 * h1;
}

/* Minimum-norm drive forces for the resultant F = (f0, f1), eq. (6): J (J^T J)^-1 (F - F_g). */
static void terms_distribute(const Terms *t, double f0, double f1, double u[3]) {
    const double a0 = t->jq[0][0], a1 = t->jq[0][1], b0 = t->jq[1][0], b1 = t->jq[1][1];
    const double c0 = t->jq[2][0], c1 = t->jq[2][1];
    const double s11 = a0 * a0 + b0 * b0 + c0 * c0;
    const double s12 = a0 * a1 + b0 * b1 + c0 * c1;
    const double s22 = a1 * a1 + b1 * b1 + c1 * c1;
    const double d0 = f0 - t->fg0, d1 = f1 - t->fg1;
    const double det = s11 * s22 - s12 * s12;
    const double l0 = (s22 * d0 - s12 * d1) / det;
    const double l1 = (s11 * d1 - s12 * d0) / det;
    u[0] = a0 * l0 + a1 * l1;
    u[1] = b0 * l0 + b1 * l1;
    u[2] = c0 * l0 + c1 * l1;
}

/* J (J^T J)^-1 J^T u: the part of drive forces u that moves the platform (in place). */
static void terms_project_range(const Terms *t, double u[3]) {
    const double a0 = t->jq[0][0], a1 = t->jq[0][1], b0 = t->jq[1][0], b1 = t->jq[1][1];
    const double c0 = t->jq[2][0], c1 = t->jq[2][1];
    const double s11 = a0 * a0 + b0 * b0 + c0 * c0;
    const double s12 = a0 * a1 + b0 * b1 + c0 * c1;
    const double s22 = a1 * a1 + b1 * b1 + c1 * c1;
    const double d0 = a0 * u[0] + b0 * u[1] + c0 * u[2];
    const double d1 = a1 * u[0] + b1 * u[1] + c1 * u[2];
    const double det = s11 * s22 - s12 * s12;
    const double l0 = (s22 * d0 - s12 * d1) / det;
    const double l1 = (s11 * d1 - s12 * d0) / det;
    u[0] = a0 * l0 + a1 * l1;
    u[1] = b0 * l0 + b1 * l1;
    u[2] = c0 * l0 + c1 * l1;
}

/* Drive positions q = a + sqrt(L^2 - b^2) (inverse kinematics): 0, or 1 + the leg out of reach. */
static int inverse_kinematics(const ModelObject *mo, double x, double z, double q[3]) {
    for (int i = 0; i < 3; i++) {
        double a, b, root;
        if (leg_ik(&mo->leg[i], x, z, &a, &b, &root) != 0) return i + 1;
        q[i] = a + root;
    }
    return 0;
}

static int Model_init(ModelObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"p0", "e", "length", "arm_com", "m_arm", "m_qq", "m_pp", "g_q",
                             "m_platform", "f_platform", "gravity", NULL};
    PyObject *o[11];
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOOOOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                                     &o[6], &o[7], &o[8], &o[9], &o[10]))
        return -1;
    double p0[6], e[6], length[3], com[6], m_a[3], m_qq[3], m_pp[3], g_q[3], m_plat[2], f_plat[2], grav[2];
    if (read_flat(o[0], p0, 6, "p0 (3, 2)") < 0 || read_flat(o[1], e, 6, "e (3, 2)") < 0 ||
        read_flat(o[2], length, 3, "length (3,)") < 0 || read_flat(o[3], com, 6, "arm_com (3, 2)") < 0 ||
        read_flat(o[4], m_a, 3, "m_arm (3,)") < 0 || read_flat(o[5], m_qq, 3, "m_qq (3,)") < 0 ||
        read_flat(o[6], m_pp, 3, "m_pp (3,)") < 0 || read_flat(o[7], g_q, 3, "g_q (3,)") < 0 ||
        read_flat(o[8], m_plat, 2, "m_platform (2,)") < 0 || read_flat(o[9], f_plat, 2, "f_platform (2,)") < 0 ||
        read_flat(o[10], grav, 2, "gravity (2,)") < 0)
        return -1;
    for (int i = 0; i < 3; i++) {
        LegConst *c = &self->leg[i];
        c->p0x = p0[2 * i], c->p0z = p0[2 * i + 1], c->ex = e[2 * i], c->ez = e[2 * i + 1], c->length = length[i];
        c->rx = com[2 * i], c->rz = com[2 * i + 1], c->m_a = m_a[i], c->m_qq = m_qq[i], c->m_pp = m_pp[i];
        c->gq = g_q[i];
    }
    self->mp0 = m_plat[0], self->mp1 = m_plat[1], self->gp0 = f_plat[0], self->gp1 = f_plat[1];
    self->grav_x = grav[0], self->grav_z = grav[1];
    return 0;
}

static PyObject *pair(double a, double b) { return Py_BuildValue("(dd)", a, b); }

/* Model.evaluate(x, z): the model terms at y as tuples, or None (out of reach): q (3) drive positions,
 * jq, jphi (3 x 2) rows of R (2), kv (3 x 2) with R^T (g0 - M R' y') = sum_i kv_i (jphi_i . y')^2,
 * mass (11, 12, 22) of R^T M R (3), g (11, 12, 22) = (R^T M R)^-1 (5), fg (2) = F_g (4). */
static PyObject *Model_evaluate(ModelObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "evaluate(x, z) takes 2 numbers");
        return NULL;
    }
    double x = PyFloat_AsDouble(args[0]), z = PyFloat_AsDouble(args[1]);
    if (PyErr_Occurred()) return NULL;
    Terms t;
    if (evaluate_terms(self, x, z, &t) != 0) Py_RETURN_NONE;
    PyObject *rows[3][3];
    for (int i = 0; i < 3; i++) {
        rows[0][i] = pair(t.jq[i][0], t.jq[i][1]);
        rows[1][i] = pair(t.jphi[i][0], t.jphi[i][1]);
        rows[2][i] = pair(t.kv[i][0], t.kv[i][1]);
    }
    return Py_BuildValue("((ddd)(NNN)(NNN)(NNN)(ddd)(ddd)(dd))", t.q[0], t.q[1], t.q[2], rows[0][0], rows[0][1],
                         rows[0][2], rows[1][0], rows[1][1], rows[1][2], rows[2][0], rows[2][1], rows[2][2], t.m11,
                         t.m12, t.m22, t.g11, t.g12, t.g22, t.fg0, t.fg1);
}

/* Model.gravity(x, z): gravity compensation distribute(y, 0) (3,) [N], eq. (6) with F = 0, or None. */
static PyObject *Model_gravity(ModelObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "gravity(x, z) takes 2 numbers");
        return NULL;
    }
    double x = PyFloat_AsDouble(args[0]), z = PyFloat_AsDouble(args[1]);
    if (PyErr_Occurred()) return NULL;
    Terms t;
    double u[3];
    if (evaluate_terms(self, x, z, &t) != 0) Py_RETURN_NONE;
    terms_distribute(&t, 0.0, 0.0, u);
    if (!isfinite(u[0] + u[1] + u[2])) Py_RETURN_NONE;
    return new_vector(u, 3);
}

/* Model.inverse_kinematics(x, z): drive positions (3,) [m], or None if out of reach. */
static PyObject *Model_inverse_kinematics(ModelObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "inverse_kinematics(x, z) takes 2 numbers");
        return NULL;
    }
    double x = PyFloat_AsDouble(args[0]), z = PyFloat_AsDouble(args[1]);
    if (PyErr_Occurred()) return NULL;
    double q[3];
    if (inverse_kinematics(self, x, z, q) != 0) Py_RETURN_NONE;
    return new_vector(q, 3);
}

static PyMethodDef Model_methods[] = {
    {"evaluate", (PyCFunction)(void (*)(void))Model_evaluate, METH_FASTCALL,
     "evaluate(x, z) -> (q, jq, jphi, kv, mass, g, fg) or None: the model terms at y = (x, z)."},
    {"gravity", (PyCFunction)(void (*)(void))Model_gravity, METH_FASTCALL,
     "gravity(x, z) -> ndarray (3,) [N] or None: the gravity compensation distribute(y, 0), eq. (6)."},
    {"inverse_kinematics", (PyCFunction)(void (*)(void))Model_inverse_kinematics, METH_FASTCALL,
     "inverse_kinematics(x, z) -> ndarray (3,) [m] or None (out of reach)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star._kernels.Model",
    .tp_doc = PyDoc_STR("Model(p0, e, length, arm_com, m_arm, m_qq, m_pp, g_q, m_platform, f_platform, gravity): "
                        "the reduced model (2)-(6) of RobotModel in closed form, compiled."),
    .tp_basicsize = sizeof(ModelObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Model_init,
    .tp_methods = Model_methods,
};

/* ===================================================================== ForwardKinematics */
typedef struct {
    PyObject_HEAD
    double legs[3][5]; /* p0x, p0z, ex, ez, L */
    double tol;
    int max_iter;
} FKObject;

static int FK_init(FKObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"p0", "e", "length", "tol", "max_iter", NULL};
    PyObject *p0o, *eo, *lo;
    double p0[6], e[6], length[3];
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOdi", kwlist, &p0o, &eo, &lo, &self->tol, &self->max_iter))
        return -1;
    if (read_flat(p0o, p0, 6, "p0 (3, 2)") < 0 || read_flat(eo, e, 6, "e (3, 2)") < 0 ||
        read_flat(lo, length, 3, "length (3,)") < 0)
        return -1;
    for (int i = 0; i < 3; i++) {
        double *l = self->legs[i];
        l[0] = p0[2 * i], l[1] = p0[2 * i + 1], l[2] = e[2 * i], l[3] = e[2 * i + 1], l[4] = length[i];
    }
    return 0;
}

/* ForwardKinematics(q): platform position (2,) [m] from drive positions q (3,) [m], or None
 * (q not finite, or no finite result: the Python reference then raises). */
static PyObject *FK_call(FKObject *self, PyObject *args, PyObject *kwds) {
    PyObject *qobj;
    if (kwds != NULL || PyTuple_GET_SIZE(args) != 1) {
        PyErr_SetString(PyExc_TypeError, "ForwardKinematics takes one argument q");
        return NULL;
    }
    qobj = PyTuple_GET_ITEM(args, 0);
    double q[3];
    if (read_vector(qobj, q, 3, "drive positions q") < 0) return NULL;
    if (!(isfinite(q[0]) && isfinite(q[1]) && isfinite(q[2]))) Py_RETURN_NONE;
    double c[3][4]; /* centre x, z, L, |c|^2 - L^2 */
    for (int i = 0; i < 3; i++) {
        const double *l = self->legs[i];
        const double cx = l[0] + q[i] * l[2], cz = l[1] + q[i] * l[3];
        c[i][0] = cx, c[i][1] = cz, c[i][2] = l[4], c[i][3] = cx * cx + cz * cz - l[4] * l[4];
    }
    /* Radical centre: 2 (c_i - c_0) . y = |c_i|^2 - L_i^2 - (|c_0|^2 - L_0^2), i = 1, 2. */
    const double a11 = 2.0 * (c[1][0] - c[0][0]), a12 = 2.0 * (c[1][1] - c[0][1]);
    const double a21 = 2.0 * (c[2][0] - c[0][0]), a22 = 2.0 * (c[2][1] - c[0][1]);
    const double b1 = c[1][3] - c[0][3], b2 = c[2][3] - c[0][3];
    double det = a11 * a22 - a12 * a21;
    double y[2] = {(a22 * b1 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det};
    /* Gauss-Newton on |y - c_i| - L_i with the 2x2 normal equations in closed form. */
    for (int it = 0; it < self->max_iter; it++) {
        double n11 = 0.0, n12 = 0.0, n22 = 0.0, g0 = 0.0, g1 = 0.0;
        for (int i = 0; i < 3; i++) {
            const double dx = y[0] - c[i][0], dz = y[1] - c[i][1];
            const double dist = sqrt(dx * dx + dz * dz);
            const double r = dist - c[i][2];
            const double jx = dx / dist, jz = dz / dist;
            n11 += jx * jx;
            n12 += jx * jz;
            n22 += jz * jz;
            g0 += jx * r;
            g1 += jz * r;
        }
        det = n11 * n22 - n12 * n12;
        const double sx = -(n22 * g0 - n12 * g1) / det, sz = -(n11 * g1 - n12 * g0) / det;
        y[0] += sx;
        y[1] += sz;
        if (sqrt(sx * sx + sz * sz) < self->tol) break;
    }
    if (!(isfinite(y[0]) && isfinite(y[1]))) Py_RETURN_NONE;
    return new_vector(y, 2);
}

static PyTypeObject FKType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star._kernels.ForwardKinematics",
    .tp_doc = PyDoc_STR("ForwardKinematics(p0, e, length, tol, max_iter): kinematics.forward_kinematics, compiled."),
    .tp_basicsize = sizeof(FKObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)FK_init,
    .tp_call = (ternaryfunc)FK_call,
};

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
    double *d = self->state, *integ = self->state + 3, *e_prev = self->state + 6;
    const int known = self->state[9] != 0.0;
    for (int i = 0; i < 3; i++) {
        const double ei = q_ref[i] - q[i];
        const double epi = known ? e_prev[i] : ei;
        const double di = self->alpha * d[i] + (1.0 - self->alpha) * self->kd * (ei - epi) / self->ts; /* filtered D */
        double i_new = integ[i] + self->ki * self->ts * ei;
        double ui = self->kp * ei + i_new + di;
        /* Clamping: hold the integrator where it would push a saturated output further out. */
        if (self->clamp && fabs(ui) > self->limit[i] && sign(ui) == sign(ei)) {
            i_new = integ[i];
            ui = self->kp * ei + i_new + di;
        }
        d[i] = di;
        integ[i] = i_new;
        e_prev[i] = ei;
        const double lim = self->limit[i];
        u[i] = fmin(fmax(ui, -lim), lim);
        if (isnan(ui)) u[i] = ui;
    }
    self->state[9] = 1.0;
    return new_vector(u, 3); /* NaN only if a gain or the state is NaN: the caller checks */
}

static PyMethodDef PSD_methods[] = {
    {"step", (PyCFunction)(void (*)(void))PSD_step, METH_FASTCALL,
     "step(q, wx, wz) -> ndarray (3,) [N] or None: one PSD step (controllers.psd)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject PSDType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star._kernels.PSD",
    .tp_doc = PyDoc_STR("PSD(model, kp, ki, kd, ts, alpha, limit, anti_windup, state): the PSD law of "
                        "controllers.psd, compiled; it updates the state array (10,) in place."),
    .tp_basicsize = sizeof(PSDObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)PSD_init,
    .tp_dealloc = (destructor)PSD_dealloc,
    .tp_methods = PSD_methods,
};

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

/* a2 of (7)-(8) at y' = (v0, v1), row-major, from f_x = f(y, y'): the differences of
 * linearization.difference_linearization for two velocities, zeros treated the same way. */
static void velocity_matrix_2(const Terms *t, double v0, double v1, const double f_x[2], double eps, double a2[4]) {
    double lo[2] = {0.0, 0.0}, hi[2];
    /* Column 0: f(y, y'_0, y'_1) - f(y, 0, y'_1), divided by y'_0 (or eps), eq. (8). */
    if (v1 != 0.0) terms_f(t, 0.0, v1, lo); /* f(y, 0) = 0 */
    if (fabs(v0) < eps) {
        terms_f(t, eps, v1, hi);
        a2[0] = (hi[0] - lo[0]) / eps, a2[2] = (hi[1] - lo[1]) / eps;
    } else {
        a2[0] = (f_x[0] - lo[0]) / v0, a2[2] = (f_x[1] - lo[1]) / v0;
    }
    /* Column 1: f(y, 0, y'_1) - f(y, 0, 0), divided by y'_1 (or eps), eq. (8). */
    if (fabs(v1) < eps) {
        terms_f(t, 0.0, eps, hi);
        a2[1] = hi[0] / eps, a2[3] = hi[1] / eps;
    } else {
        a2[1] = lo[0] / v1, a2[3] = lo[1] / v1;
    }
}

/* The series of controllers.predictor: alpha = A2 Ts (row-major), its trace and determinant, and the
 * series order; 0, or -1 if N |alpha| > SERIES_RADIUS. Shared by markov and discrete_model. */
static int series(const GPCObject *self, const double a2[4], double al[4], double *tr, double *det, int *order) {
    const double ts = self->ts;
    al[0] = a2[0] * ts, al[1] = a2[1] * ts, al[2] = a2[2] * ts, al[3] = a2[3] * ts;
    const double radius = fmax(fabs(al[0]) + fabs(al[2]), fabs(al[1]) + fabs(al[3]));
    if (!(radius * self->n <= SERIES_RADIUS)) return -1;
    *tr = al[0] + al[3];
    *det = al[0] * al[3] - al[1] * al[2];
    /* Series order: smallest K with (N |alpha|)^(K+1) / (K+1)! < 1e-17 (the terms left out). */
    const double x = radius * self->n;
    int k = 0;
    double term = x;
    while (k < SERIES_ORDER && term > 1e-17) {
        k += 1;
        term *= x / (k + 1);
    }
    *order = k;
    return 0;
}

/* The closed-form prediction of controllers.predictor: free response (N, 2) into free, the Markov parameters H_j and
 * their running sums into h and h_sum (h_sum only if N_u < N), stored by input column:
 * h[c 2N + 2(j-1) + r] = H_j[r][c] (the columns of G, eq. (12)). 0, or -1 beyond the radius. */
static int markov(GPCObject *self, const double a2[4], const double bg[2][3], const double d[2],
                  const double y[2], const double d1[2], double *free, double *h, double *h_sum) {
    const double ts = self->ts;
    const int n = self->n, nu = self->nu, width = 2 + 2 * nu;
    double al[4], tr, det;
    int order;
    if (series(self, a2, al, &tr, &det, &order) != 0) return -1;
    const double a11 = al[0], a12 = al[1], a21 = al[2], a22 = al[3];
    /* Basis rows: [j-term; constant; alpha (scaled d, Ts^2 Bg); (scaled d, Ts^2 Bg)]. */
    const double t2 = ts * ts;
    const double ds0 = self->incremental ? t2 * d[0] : ts * d[0], ds1 = self->incremental ? t2 * d[1] : ts * d[1];
    double basis[4][8];
    memset(basis, 0, sizeof(basis));
    if (self->incremental) basis[0][0] = ts * d1[0], basis[0][1] = ts * d1[1];
    basis[1][0] = y[0], basis[1][1] = y[1];
    basis[2][0] = a11 * ds0 + a12 * ds1, basis[2][1] = a21 * ds0 + a22 * ds1;
    basis[3][0] = ds0, basis[3][1] = ds1;
    for (int c = 0; c < nu; c++) {
        const double r0 = t2 * bg[0][c], r1 = t2 * bg[1][c];
        basis[2][2 + c] = a11 * r0 + a12 * r1;
        basis[2][2 + nu + c] = a21 * r0 + a22 * r1;
        basis[3][2 + c] = r0;
        basis[3][2 + nu + c] = r1;
    }
    /* Cayley-Hamilton: alpha^m = p_m alpha + q_m I; rows of the coefficients times the basis. */
    double *prod = self->scratch; /* (order + 3, width) */
    for (int c = 0; c < width; c++) {
        prod[0 * width + c] = basis[0][c];
        prod[1 * width + c] = basis[1][c];
        prod[2 * width + c] = basis[3][c];
    }
    double p = 0.0, q = 1.0;
    for (int k = 1; k <= order; k++) {
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn;
        for (int c = 0; c < width; c++) prod[(2 + k) * width + c] = p * basis[2][c] + q * basis[3][c];
    }
    /* All N blocks: every block is a alpha + b I, eqs. (11)-(12), (14). */
    const int kk = order + 3, stride = SERIES_ORDER + 3;
    const double *coef = self->coef;
    for (int i = 0; i < n; i++) { /* free response rows: columns 0, 1 */
        double s0 = 0.0, s1 = 0.0;
        const double *row = coef + (size_t)i * stride;
        for (int r = 0; r < kk; r++) {
            s0 += row[r] * prod[r * width];
            s1 += row[r] * prod[r * width + 1];
        }
        free[2 * i] = s0, free[2 * i + 1] = s1;
    }
    const int blocks = self->n_u < n ? 2 : 1;
    for (int part = 0; part < blocks; part++) {
        double *out = part == 0 ? h : h_sum;
        for (int i = 0; i < n; i++) {
            const double *row = coef + (size_t)((1 + part) * n + i) * stride;
            double acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; /* H_(i+1) row-major (2, nu) */
            for (int r = 0; r < kk; r++) {
                const double a = row[r], *pr = prod + r * width + 2;
                for (int c = 0; c < 2 * nu; c++) acc[c] += a * pr[c];
            }
            for (int c = 0; c < nu; c++) {
                out[(size_t)c * 2 * n + 2 * i] = acc[c];
                out[(size_t)c * 2 * n + 2 * i + 1] = acc[nu + c];
            }
        }
    }
    return 0;
}

/* The ZOH model (10) in closed form from the same series: A (4, 4) and B (4, nu) of the ZOH model (10) in closed form,
 * A = [[I, Ts phi1], [0, exp(alpha)]], B = [[Ts^2 phi2 Bg], [Ts phi1 Bg]]; 0, or -1 beyond the
 * radius (where markov declines too). */
static int discrete_model(const GPCObject *self, const double a2[4], const double bg[2][3], double a[4][4],
                          double b[4][3]) {
    const double ts = self->ts;
    const int nu = self->nu;
    double al4[4], tr, det;
    int order;
    if (series(self, a2, al4, &tr, &det, &order) != 0) return -1;
    const double a11 = al4[0], a12 = al4[1], a21 = al4[2], a22 = al4[3];
    /* exp(alpha), phi1, phi2 = sum c_m alpha^m, alpha^m = p_m alpha + q_m I. */
    double sa[3] = {0.0, 0.0, 0.0}, si[3] = {0.0, 0.0, 0.0};
    double p = 0.0, q = 1.0, fact = 1.0;
    for (int m = 0; m <= order; m++) {
        const double c[3] = {1.0 / fact, 1.0 / (fact * (m + 1)), 1.0 / (fact * (m + 1) * (m + 2))};
        for (int r = 0; r < 3; r++) {
            sa[r] += c[r] * p;
            si[r] += c[r] * q;
        }
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn, fact = fact * (m + 1);
    }
    const double al[2][2] = {{a11, a12}, {a21, a22}};
    double e[2][2], phi1[2][2], phi2[2][2];
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            const double id = i == j ? 1.0 : 0.0;
            e[i][j] = sa[0] * al[i][j] + si[0] * id;
            phi1[i][j] = sa[1] * al[i][j] + si[1] * id;
            phi2[i][j] = sa[2] * al[i][j] + si[2] * id;
        }
    memset(a, 0, 16 * sizeof(double));
    for (int i = 0; i < 2; i++) {
        a[i][i] = 1.0;
        for (int j = 0; j < 2; j++) {
            a[i][2 + j] = ts * phi1[i][j];
            a[2 + i][2 + j] = e[i][j];
        }
        for (int c = 0; c < nu; c++) {
            b[i][c] = ts * ts * (phi2[i][0] * bg[0][c] + phi2[i][1] * bg[1][c]);
            b[2 + i][c] = ts * (phi1[i][0] * bg[0][c] + phi1[i][1] * bg[1][c]);
        }
    }
    return 0;
}

/* DelayCompensation.present_state: X(k) from the delayed state x (4 or 6,) and the inputs designed
 * since (past: rows oldest first, zeros before the first step), X(j+1) = A X(j) + B v(j),
 * eq. (10); for the incremental GPC on the model (14) built from (A, B). In place. */
static void present_state(const GPCObject *self, const double a[4][4], const double b[4][3], const double *past,
                          int rows, double *x) {
    const int nu = self->nu, nx = self->incremental ? 6 : 4;
    double at[6][6], bt[6][3];
    memset(at, 0, sizeof(at));
    memset(bt, 0, sizeof(bt));
    if (self->incremental) { /* eq. (14): [[I, C A Ts], [0, A]], [[C B], [B / Ts]] */
        at[0][0] = at[1][1] = 1.0;
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 4; j++) at[i][2 + j] = a[i][j] * self->ts;
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++) at[2 + i][2 + j] = a[i][j];
        for (int c = 0; c < nu; c++) {
            bt[0][c] = b[0][c], bt[1][c] = b[1][c];
            for (int i = 0; i < 4; i++) bt[2 + i][c] = b[i][c] / self->ts;
        }
    } else {
        for (int i = 0; i < 4; i++) {
            for (int j = 0; j < 4; j++) at[i][j] = a[i][j];
            for (int c = 0; c < nu; c++) bt[i][c] = b[i][c];
        }
    }
    for (int r = 0; r < rows; r++) {
        const double *v = past + (size_t)r * nu;
        double xn[6];
        for (int i = 0; i < nx; i++) {
            double s = 0.0;
            for (int j = 0; j < nx; j++) s += at[i][j] * x[j];
            double t = 0.0;
            for (int c = 0; c < nu; c++) t += bt[i][c] * v[c];
            xn[i] = s + t;
        }
        memcpy(x, xn, (size_t)nx * sizeof(double));
    }
}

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

/* The inputs of one step, parsed from GPC.step's arguments. */
typedef struct {
    double y[2], p[2], pp[2]; /* y(k), y(k-1), y(k-2) [m] */
    double mask[3];           /* 1: drive in use, 0: failed */
    int masked;
    double *action_out;       /* u(k-1) of the incremental GPC, updated in place (or NULL) */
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

/* GPC.step's arguments (y, p, pp, w, action[, past[, mask]]) into `in` and self->wbuf. */
static int parse_step(GPCObject *self, PyObject *const *args, Py_ssize_t nargs, StepInput *in) {
    if (nargs < 5 || nargs > 7) {
        PyErr_SetString(PyExc_TypeError, "step(y, p, pp, w, action[, past[, mask]]) takes 5 to 7 arguments");
        return -1;
    }
    if (GPC_check_ready(self) < 0) return -1;
    const int nu = self->nu;
    in->mask[0] = in->mask[1] = in->mask[2] = 1.0;
    in->masked = nargs == 7 && args[6] != Py_None;
    if (in->masked && read_vector(args[6], in->mask, 3, "mask") < 0) return -1;
    if (read_vector(args[0], in->y, 2, "y") < 0 || read_vector(args[1], in->p, 2, "p") < 0 ||
        read_vector(args[2], in->pp, 2, "pp") < 0)
        return -1;
    if (read_window(self, args[3]) < 0) return -1;
    in->action_out = NULL;
    if (self->incremental) {
        in->action_out = contiguous_doubles(args[4], nu, "action");
        if (in->action_out == NULL) return -1;
    }
    in->past = NULL;
    in->past_rows = 0;
    if (nargs >= 6 && args[5] != Py_None) {
        PyObject *po = args[5];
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

/* The model at y(k) and its linearization: the terms t, A2 of (7)-(9) and the input block
 * Bg (2, nu) of B_c; 0, or -1 if y is out of reach. */
static int linearized_model(const GPCObject *self, const StepInput *in, double v0, double v1, Terms *t,
                            double a2[4], double bg[2][3]) {
    if (evaluate_terms(self->model, in->y[0], in->y[1], t) != 0) return -1; /* eqs. (2)-(5) */
    if (in->masked) /* drives lost (fault_aware): their rows of J zeroed, eqs. (4), (6) */
        for (int i = 0; i < 3; i++) t->jq[i][0] *= in->mask[i], t->jq[i][1] *= in->mask[i];
    double f_x[2];
    terms_f(t, v0, v1, f_x);                          /* eq. (5) */
    velocity_matrix_2(t, v0, v1, f_x, self->eps, a2); /* eqs. (7)-(9) */
    if (self->nu == 2) { /* B_c = [0; g(y)], eq. (5) */
        bg[0][0] = t->g11, bg[0][1] = t->g12, bg[1][0] = t->g12, bg[1][1] = t->g22;
    } else { /* B_c = [0; g J^T]: drive forces beyond gravity compensation, eq. (4) */
        for (int i = 0; i < 3; i++) {
            bg[0][i] = t->g11 * t->jq[i][0] + t->g12 * t->jq[i][1];
            bg[1][i] = t->g12 * t->jq[i][0] + t->g22 * t->jq[i][1];
        }
    }
    return 0;
}

/* A reading d samples old: the present state (yf, d1, d) predicted by the model (10) / (14)
 * with the inputs designed since; 0, or -1 beyond the series radius. */
static int delayed_state(const GPCObject *self, const StepInput *in, const double a2[4], const double bg[2][3],
                         double yf[2], double d1[2], double d[2]) {
    double a[4][4], b[4][3], x[6];
    if (discrete_model(self, a2, bg, a, b) != 0) return -1;
    x[0] = yf[0], x[1] = yf[1];
    if (self->incremental) {
        x[2] = d1[0], x[3] = d1[1], x[4] = d[0], x[5] = d[1];
    } else {
        x[2] = d[0], x[3] = d[1];
    }
    present_state(self, a, b, in->past, in->past_rows, x);
    yf[0] = x[0], yf[1] = x[1];
    if (self->incremental) {
        d1[0] = x[2], d1[1] = x[3], d[0] = x[4], d[1] = x[5];
    } else {
        d[0] = x[2], d[1] = x[3];
    }
    return 0;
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

/* GPC.step(y, p, pp, w, action[, past[, mask]]): one step of controllers.gpc_controller.GPC.
 *
 * y, p, pp: y(k), y(k-1), y(k-2) (2,) [m] (p = y, pp = p before enough samples) of the reading;
 * w (N, 2) [m]; action: the incremental GPC's u(k-1) (nu,), updated in place, or None (full
 * actions); past: for a reading d samples old, the d inputs designed since (d, nu), oldest
 * first (zeros before the first step), or None (d = 0); mask: 1 for a drive in use, 0 for a
 * failed one (3,), or None (all in use).
 * Returns (u (3,) [N], designed (nu,)), or None (the caller runs the reference). */
static PyObject *GPC_step(GPCObject *self, PyObject *const *args, Py_ssize_t nargs) {
    StepInput in;
    if (parse_step(self, args, nargs, &in) < 0) return NULL;
    const int n = self->n, nu = self->nu;
    const double ts = self->ts;
    /* Backward differences from measured positions only: y'(k), and d2 of (15). */
    const double v0 = (in.y[0] - in.p[0]) / ts, v1 = (in.y[1] - in.p[1]) / ts;
    double d[2] = {v0, v1}, d1[2] = {v0, v1}, yf[2] = {in.y[0], in.y[1]};
    if (self->incremental) {
        d[0] = (v0 - (in.p[0] - in.pp[0]) / ts) / ts;
        d[1] = (v1 - (in.p[1] - in.pp[1]) / ts) / ts;
    }
    Terms t;
    double a2[4], bg[2][3];
    if (linearized_model(self, &in, v0, v1, &t, a2, bg) != 0) Py_RETURN_NONE;
    if (in.past != NULL && delayed_state(self, &in, a2, bg, yf, d1, d) != 0) Py_RETURN_NONE;
    /* H_1 ... H_N and their running sums, by input column, eqs. (10)-(12) / (14). */
    double *z = self->z, *free = self->freebuf, *v = self->vbuf;
    if (markov(self, a2, bg, d, yf, d1, free, z, z + (npy_intp)n * 2 * nu) != 0) Py_RETURN_NONE;
    if (criterion(self, free, self->wbuf, v) != 0) Py_RETURN_NONE; /* eqs. (17)-(19) */
    double designed[3] = {v[0], v[1], nu == 3 ? v[2] : 0.0};
    double action[3] = {0.0, 0.0, 0.0}, u[3];
    if (self->incremental) memcpy(action, in.action_out, (size_t)nu * sizeof(double));
    drive_forces(self, &t, designed, action, u);
    if (!isfinite(u[0] + u[1] + u[2])) Py_RETURN_NONE;
    if (self->incremental) memcpy(in.action_out, action, (size_t)nu * sizeof(double));
    PyObject *uo = new_vector(u, 3);
    PyObject *dobj = uo != NULL ? new_vector(designed, nu) : NULL;
    if (dobj == NULL) {
        Py_XDECREF(uo);
        return NULL;
    }
    return Py_BuildValue("(NN)", uo, dobj);
}

/* GPC.time_qr(aug, repeats): seconds of each bare dgeqrf call on a copy of the stacked system
 * aug = [S | r] (Fortran order), the same call and workspace as step (benchmarks/run.py). */
static PyObject *GPC_time_qr(GPCObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "time_qr(aug, repeats) takes 2 arguments");
        return NULL;
    }
    if (GPC_check_ready(self) < 0) return NULL;
    const int m = self->m, ncol = self->cols + 1;
    PyObject *aobj = args[0];
    if (!PyArray_Check(aobj) || PyArray_TYPE((PyArrayObject *)aobj) != NPY_DOUBLE ||
        !PyArray_IS_F_CONTIGUOUS((PyArrayObject *)aobj) || PyArray_NDIM((PyArrayObject *)aobj) != 2 ||
        PyArray_DIM((PyArrayObject *)aobj, 0) != m || PyArray_DIM((PyArrayObject *)aobj, 1) != ncol) {
        PyErr_Format(PyExc_TypeError, "aug must be a Fortran-ordered float64 array of shape (%d, %d)", m, ncol);
        return NULL;
    }
    const long repeats = PyLong_AsLong(args[1]);
    if (repeats < 1) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "repeats must be >= 1");
        return NULL;
    }
    npy_intp nr = repeats;
    PyObject *out = PyArray_SimpleNew(1, &nr, NPY_DOUBLE);
    if (out == NULL) return NULL;
    double *times = (double *)PyArray_DATA((PyArrayObject *)out);
    const double *src = (const double *)PyArray_DATA((PyArrayObject *)aobj);
    int info = 0, lwork = self->lwork, mm = m, nc = ncol;
    for (long i = 0; i < repeats; i++) {
        memcpy(self->r_copy, src, (size_t)m * ncol * sizeof(double));
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        dgeqrf_(&mm, &nc, self->r_copy, &mm, self->tau, self->work, &lwork, &info);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        times[i] = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    }
    return out;
}

static PyObject *GPC_get_lwork(GPCObject *self, void *closure) { return PyLong_FromLong(self->lwork); }

static PyGetSetDef GPC_getset[] = {
    {"lwork", (getter)GPC_get_lwork, NULL, "LAPACK workspace of the QR (doubles).", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyMethodDef GPC_methods[] = {
    {"step", (PyCFunction)(void (*)(void))GPC_step, METH_FASTCALL,
     "step(y, p, pp, w, action[, past[, mask]]) -> (u (3,), designed (nu,)) or None: one fast GPC step."},
    {"time_qr", (PyCFunction)(void (*)(void))GPC_time_qr, METH_FASTCALL,
     "time_qr(aug, repeats) -> ndarray [s]: the step's bare dgeqrf call on aug, timed per call."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject GPCType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star._kernels.GPC",
    .tp_doc = PyDoc_STR("GPC(model, n, n_o, n_u, nu, incremental, ts, eps, coef, qy, qu): one step of "
                        "controllers.gpc_controller.GPC, compiled (coef: SecondOrderPredictor.coefficients, "
                        "qy (rows of the outputs past N_o), qu (N_u nu))."),
    .tp_basicsize = sizeof(GPCObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)GPC_init,
    .tp_dealloc = (destructor)GPC_dealloc,
    .tp_methods = GPC_methods,
    .tp_getset = GPC_getset,
};

/* ================================================================================ module */
static struct PyModuleDef kernels_module = {
    PyModuleDef_HEAD_INIT, "sliding_star._kernels",
    "Compiled implementations of the robot model, the platform sensor, the PSD and the GPC step.", -1, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    import_array();
    if (load_lapack() < 0) return NULL;
    PyTypeObject *types[] = {&ModelType, &FKType, &PSDType, &GPCType};
    const char *names[] = {"Model", "ForwardKinematics", "PSD", "GPC"};
    for (int i = 0; i < 4; i++)
        if (PyType_Ready(types[i]) < 0) return NULL;
    PyObject *mod = PyModule_Create(&kernels_module);
    if (mod == NULL) return NULL;
    for (int i = 0; i < 4; i++) {
        Py_INCREF(types[i]);
        if (PyModule_AddObject(mod, names[i], (PyObject *)types[i]) < 0) {
            Py_DECREF(types[i]);
            Py_DECREF(mod);
            return NULL;
        }
    }
    return mod;
}
