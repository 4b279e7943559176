/* The methods of sliding_star.model._mjcf_kernels.Model: each parses its arguments, runs the
 * kernel and returns what the reference returns, or None (the reference then runs the call).
 * Part of sliding_star.model._mjcf_kernels: included once by _mjcf_kernels.c. */
#ifndef SLIDING_STAR_MJCF_METHODS_H
#define SLIDING_STAR_MJCF_METHODS_H

/* The optional guess (nv,) argument into o->guess: the pointer, NULL for None or absent; -1 in
 * *bad for anything else. */
static const double *optional_guess(MjcfModel *o, PyObject *const *args, Py_ssize_t nargs, Py_ssize_t at,
                                    int *bad) {
    *bad = 0;
    if (nargs <= at || args[at] == Py_None) return NULL;
    if (input_vector(args[at], o->guess, o->nv) < 0) *bad = 1;
    return o->guess;
}

static PyObject *new_matrix(const double *v, npy_intp rows, npy_intp cols) {
    npy_intp dims[2] = {rows, cols};
    PyObject *a = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    if (a != NULL) memcpy(PyArray_DATA((PyArrayObject *)a), v, (size_t)(rows * cols) * sizeof(double));
    return a;
}

/* The PointEvaluation of point p with g (k, k) and f (n, k): the evaluation type called on
 * (s, reduced_mass, g, drive_jacobian, gravity_force, f); steals f. */
static PyObject *point_evaluation(MjcfModel *o, const Point *p, const double *g, PyObject *f) {
    const int k = o->k, nu = o->nu;
    double *jac = o->work; /* J = (R^T T)^T (nu, k) */
    for (int c = 0; c < nu; c++)
        for (int a = 0; a < k; a++) jac[c * k + a] = p->drive_map[a * nu + c];
    PyObject *parts[5] = {new_vector(p->s, o->nv), new_matrix(p->reduced_mass, k, k), new_matrix(g, k, k),
                          new_matrix(jac, nu, k), new_vector(p->gravity, k)};
    PyObject *out = NULL;
    if (parts[0] && parts[1] && parts[2] && parts[3] && parts[4])
        out = PyObject_CallFunctionObjArgs(o->evaluation_type, parts[0], parts[1], parts[2], parts[3], parts[4], f,
                                           NULL);
    for (int i = 0; i < 5; i++) Py_XDECREF(parts[i]);
    Py_DECREF(f);
    return out;
}

/* evaluate(y, velocities, guess=None): GenericModel.evaluate, one loop closure and the terms
 * at y for m velocities (m, k): a PointEvaluation, or None. */
static PyObject *Model_evaluate(MjcfModel *o, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 2 || nargs > 3) {
        PyErr_SetString(PyExc_TypeError, "evaluate(y, velocities, guess=None)");
        return NULL;
    }
    const int k = o->k;
    double y[MAX_OUTPUTS], g[MAX_OUTPUTS * MAX_OUTPUTS];
    int bad;
    const double *guess = optional_guess(o, args, nargs, 2, &bad);
    if (bad || input_vector(args[0], y, k) < 0) Py_RETURN_NONE;
    PyArrayObject *vel = (PyArrayObject *)PyArray_FROMANY(args[1], NPY_DOUBLE, 1, 2, NPY_ARRAY_CARRAY_RO);
    if (vel == NULL) {
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    npy_intp n = PyArray_NDIM(vel) == 1 ? 1 : PyArray_DIM(vel, 0);
    int slot = -1;
    if (PyArray_DIM(vel, PyArray_NDIM(vel) - 1) == k && n > 0) slot = closed_point(o, y, guess);
    if (slot < 0 || small_inverse(o, o->pool[slot].reduced_mass, g) < 0) {
        Py_DECREF(vel);
        Py_RETURN_NONE;
    }
    const Point *p = &o->pool[slot];
    npy_intp dims[2] = {n, k};
    PyObject *f = PyArray_ZEROS(2, dims, NPY_DOUBLE, 0);
    if (f == NULL) {
        Py_DECREF(vel);
        return NULL;
    }
    const double *v = PyArray_DATA(vel);
    double *fo = PyArray_DATA((PyArrayObject *)f);
    for (npy_intp j = 0; j < n; j++) point_drift(o, p, g, v + j * k, fo + j * k); /* eq. (5) */
    Py_DECREF(vel);
    if (!isfinite(max_abs(fo, (int)(n * k)))) { /* a velocity pass that failed (difference_phi_dot) */
        Py_DECREF(f);
        Py_RETURN_NONE;
    }
    return point_evaluation(o, p, g, f);
}

/* acceleration(y, yd, u): GenericModel.acceleration, y'' = (R^T M R)^-1 (h + F_g + R^T T u) (k,)
 * of (4)-(5), or None. */
static PyObject *Model_acceleration(MjcfModel *o, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "acceleration(y, yd, u)");
        return NULL;
    }
    const int k = o->k, nu = o->nu;
    double y[MAX_OUTPUTS], yd[MAX_OUTPUTS], h[MAX_OUTPUTS];
    double *u = o->guess; /* nu <= nv */
    if (input_vector(args[0], y, k) < 0 || input_vector(args[1], yd, k) < 0 || input_vector(args[2], u, nu) < 0)
        Py_RETURN_NONE;
    int slot = closed_point(o, y, NULL);
    if (slot < 0 || point_acceleration(o, &o->pool[slot], yd, u, h) < 0 || !isfinite(max_abs(h, k)))
        Py_RETURN_NONE; /* eqs. (4)-(5) */
    return new_vector(h, k);
}

/* forward(q, guess=None): GenericModel.forward_configuration, the joint coordinates s (nv,) of
 * drive positions q (nu,), or None. */
static PyObject *Model_forward(MjcfModel *o, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 1 || nargs > 2) {
        PyErr_SetString(PyExc_TypeError, "forward(q, guess=None)");
        return NULL;
    }
    double q[MAX_DRIVES];
    int bad;
    const double *guess = optional_guess(o, args, nargs, 1, &bad);
    if (bad || input_vector(args[0], q, o->nu) < 0) Py_RETURN_NONE;
    npy_intp nv = o->nv;
    PyObject *s = PyArray_SimpleNew(1, &nv, NPY_DOUBLE);
    if (s == NULL) return NULL;
    if (forward_kinematics(o, q, guess, PyArray_DATA((PyArrayObject *)s)) < 0) {
        Py_DECREF(s);
        Py_RETURN_NONE;
    }
    return s;
}

#endif
