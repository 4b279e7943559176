/* The robot model (2)-(6) in closed form (Model) and the platform sensor (ForwardKinematics).
 * Part of sliding_star._kernels: included once by _kernels.c, after the parts before it. */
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

