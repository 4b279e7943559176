/* The Python types of the model: Model (the reduced model (2)-(6)) and ForwardKinematics (the
 * platform sensor). Part of sliding_star.model._kernels: included once by _kernels.c. */
static int Model_init(ModelObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"p0", "e", "length", "arm_com", "m_arm", "m_qq", "m_pp", "g_q",
                             "m_platform", "f_platform", "gravity", "damping", NULL};
    PyObject *o[12] = {NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOOOOOOO|O", kwlist, &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                                     &o[6], &o[7], &o[8], &o[9], &o[10], &o[11]))
        return -1;
    double p0[6], e[6], length[3], com[6], m_a[3], m_qq[3], m_pp[3], g_q[3], m_plat[2], f_plat[2], grav[2];
    double damping[3] = {0.0, 0.0, 0.0}; /* the drives' viscous friction [N s/m], optional */
    if (o[11] != NULL && read_flat(o[11], damping, 3, "damping (3,)") < 0) return -1;
    if (read_flat(o[0], p0, 6, "p0 (3, 2)") < 0 || read_flat(o[1], e, 6, "e (3, 2)") < 0 ||
        read_flat(o[2], length, 3, "length (3,)") < 0 || read_flat(o[3], com, 6, "arm_com (3, 2)") < 0 ||
        read_flat(o[4], m_a, 3, "m_arm (3,)") < 0 || read_flat(o[5], m_qq, 3, "m_qq (3,)") < 0 ||
        read_flat(o[6], m_pp, 3, "m_pp (3,)") < 0 || read_flat(o[7], g_q, 3, "g_q (3,)") < 0 ||
        read_flat(o[8], m_plat, 2, "m_platform (2,)") < 0 || read_flat(o[9], f_plat, 2, "f_platform (2,)") < 0 ||
        read_flat(o[10], grav, 2, "gravity (2,)") < 0)
        return -1;
    for (int i = 0; i < 3; i++) {
        LegConst *c = &self->c.leg[i];
        c->p0x = p0[2 * i], c->p0z = p0[2 * i + 1], c->ex = e[2 * i], c->ez = e[2 * i + 1], c->length = length[i];
        c->rx = com[2 * i], c->rz = com[2 * i + 1], c->m_a = m_a[i], c->m_qq = m_qq[i], c->m_pp = m_pp[i];
        c->gq = g_q[i], c->b = damping[i];
    }
    ModelConst *mc = &self->c;
    mc->mp0 = m_plat[0], mc->mp1 = m_plat[1], mc->gp0 = f_plat[0], mc->gp1 = f_plat[1];
    mc->grav_x = grav[0], mc->grav_z = grav[1];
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
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.model._kernels.Model",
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

/* ForwardKinematics(q): platform position (2,) [m] from drive positions q (3,) [m]
 * (forward_kinematics of _closed_form.h), or None (q not finite, or no finite result: the Python
 * reference then raises). */
static PyObject *FK_call(FKObject *self, PyObject *args, PyObject *kwds) {
    PyObject *qobj;
    if (kwds != NULL || PyTuple_GET_SIZE(args) != 1) {
        PyErr_SetString(PyExc_TypeError, "ForwardKinematics takes one argument q");
        return NULL;
    }
    qobj = PyTuple_GET_ITEM(args, 0);
    double q[3], y[2];
    if (read_vector(qobj, q, 3, "drive positions q") < 0) return NULL;
    if (forward_kinematics((const double *)self->legs, self->tol, self->max_iter, q, y) != 0) Py_RETURN_NONE;
    return new_vector(y, 2);
}

static PyTypeObject FKType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.model._kernels.ForwardKinematics",
    .tp_doc = PyDoc_STR("ForwardKinematics(p0, e, length, tol, max_iter): kinematics.forward_kinematics, compiled."),
    .tp_basicsize = sizeof(FKObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)FK_init,
    .tp_call = (ternaryfunc)FK_call,
};

