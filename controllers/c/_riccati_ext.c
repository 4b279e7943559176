/*
 * sliding_star.controllers._riccati: a thin CPython wrapper of _riccati.h (the square-root Riccati solver of
 * criterion (17)-(19)) for the tests and the benchmark. Python signature and checks as
 * controllers.riccati.solve_criterion_riccati; the header itself has no Python API.
 *
 * LAPACK's dgeqrf is taken from scipy.linalg.cython_lapack at import (the module's static state:
 * that function pointer and the project's two error types, set once), as sliding_star.controllers._kernels
 * does; no library is linked at build time.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <time.h>

#include "_riccati.h"
#include "_scipy_lapack.h"

static ric_geqrf_t lapack_dgeqrf = NULL;
static PyObject *parameter_error = NULL; /* sliding_star.errors.ParameterError */
static PyObject *numerical_error = NULL; /* sliding_star.errors.NumericalError */

static int load_imports(void) {
    lapack_dgeqrf = (ric_geqrf_t)scipy_lapack_function("dgeqrf");
    if (lapack_dgeqrf == NULL) return -1;
    PyObject *errors = PyImport_ImportModule("sliding_star.errors");
    if (errors == NULL) return -1;
    parameter_error = PyObject_GetAttrString(errors, "ParameterError");
    numerical_error = PyObject_GetAttrString(errors, "NumericalError");
    Py_DECREF(errors);
    return parameter_error != NULL && numerical_error != NULL ? 0 : -1;
}

/* ------------------------------------------------------------------------------ arguments */
typedef struct {
    PyArrayObject *arr[7]; /* a, b, c, x, w, qy, qu as C-contiguous float64 */
    double *qy, *qu;       /* broadcast to (N, ny) and (N_u, nu), owned */
    ric_dims d;
    int moves;
    ric_geqrf_t geqrf;
} problem;

static void problem_free(problem *p) {
    for (int i = 0; i < 7; i++) Py_XDECREF(p->arr[i]);
    PyMem_Free(p->qy);
    PyMem_Free(p->qu);
}

static int all_finite(PyArrayObject *a) {
    const double *v = (const double *)PyArray_DATA(a);
    for (npy_intp i = 0; i < PyArray_SIZE(a); i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* A penalization (scalar, (width,) or (rows, width), finite, >= 0; > 0 if `positive`) broadcast
 * to a new (rows, width) buffer, or NULL with ParameterError set. */
static double *penalization(const char *name, PyArrayObject *a, int rows, int width, int positive) {
    const int nd = PyArray_NDIM(a);
    const npy_intp size = PyArray_SIZE(a);
    const int ok = nd == 0 || (nd == 1 && PyArray_DIM(a, 0) == width) ||
                   (nd == 2 && PyArray_DIM(a, 0) == rows && PyArray_DIM(a, 1) == width);
    if (!ok) {
        PyErr_Format(parameter_error, "penalization %s must be a scalar, shape (%d,) or (%d, %d)", name, width, rows,
                     width);
        return NULL;
    }
    const double *v = (const double *)PyArray_DATA(a);
    for (npy_intp i = 0; i < size; i++) {
        if (!isfinite(v[i]) || v[i] < 0.0) {
            PyErr_Format(parameter_error, "penalization %s must be finite and >= 0 (allowed range [0, inf))", name);
            return NULL;
        }
        if (positive && v[i] == 0.0) {
            PyErr_Format(parameter_error, "penalization %s must be > 0 for the Riccati recursion (allowed range "
                         "(0, inf)); use gpc.solve_criterion (stacked QR, minimum norm) for %s = 0", name, name);
            return NULL;
        }
    }
    double *out = PyMem_Malloc((size_t)rows * width * sizeof(double));
    if (out == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    for (npy_intp i = 0; i < (npy_intp)rows * width; i++) out[i] = v[size == (npy_intp)rows * width ? i : i % size];
    return out;
}

/* Convert and check (a, b, c, x, w, qy, qu, n_o, n_u, tail, first_only, qr) into p. */
static int problem_parse(problem *p, PyObject *const *obj, int n_o, int n_u, const char *tail, int first_only,
                         const char *qr) {
    static const char *names[7] = {"A", "B", "C", "x", "w", "qy", "qu"};
    memset(p, 0, sizeof(*p));
    for (int i = 0; i < 7; i++) {
        p->arr[i] = (PyArrayObject *)PyArray_FROMANY(obj[i], NPY_DOUBLE, 0, 2, NPY_ARRAY_CARRAY_RO);
        if (p->arr[i] == NULL) {
            PyErr_Clear();
            PyErr_Format(parameter_error, "solve_criterion_riccati: %s must be a float array of at most 2 dimensions",
                         names[i]);
            return -1;
        }
        if (i < 5 && !all_finite(p->arr[i])) {
            PyErr_Format(parameter_error, "solve_criterion_riccati: %s must be finite", names[i]);
            return -1;
        }
    }
    PyArrayObject *a = p->arr[0], *b = p->arr[1], *c = p->arr[2];
    const int nx = PyArray_NDIM(a) == 2 ? (int)PyArray_DIM(a, 0) : 0;
    const int nu = PyArray_NDIM(b) == 2 ? (int)PyArray_DIM(b, 1) : 1;
    const int ny = PyArray_NDIM(c) == 2 ? (int)PyArray_DIM(c, 0) : 1;
    if (nx < 1 || PyArray_DIM(a, 1) != nx || PyArray_NDIM(b) < 1 || PyArray_DIM(b, 0) != nx || nu < 1 ||
        PyArray_NDIM(c) < 1 || PyArray_DIM(c, PyArray_NDIM(c) - 1) != nx || ny < 1 ||
        PyArray_SIZE(p->arr[3]) != nx) {
        PyErr_SetString(parameter_error, "solve_criterion_riccati: need A (nx, nx), B (nx, nu), C (ny, nx), x (nx,)");
        return -1;
    }
    PyArrayObject *w = p->arr[4];
    const npy_intp wsize = PyArray_SIZE(w);
    if (wsize == 0 || wsize % ny || (PyArray_NDIM(w) == 2 && PyArray_DIM(w, 1) != ny) || PyArray_NDIM(w) == 0) {
        PyErr_Format(parameter_error, "solve_criterion_riccati: w must have shape (N, %d) or (N*%d,)", ny, ny);
        return -1;
    }
    const int n = (int)(wsize / ny);
    if (n_o < 0 || n_o > n - 1) {
        PyErr_Format(parameter_error, "horizon N_o must be an integer in [0, N-1] = [0, %d], got %d", n - 1, n_o);
        return -1;
    }
    if (n_u < 1 || n_u > n) {
        PyErr_Format(parameter_error, "horizon N_u must be an integer in [1, N] = [1, %d], got %d", n, n_u);
        return -1;
    }
    int tail_code;
    if (strcmp(tail, "hold") == 0) tail_code = RIC_TAIL_HOLD;
    else if (strcmp(tail, "zero") == 0) tail_code = RIC_TAIL_ZERO;
    else {
        PyErr_Format(parameter_error, "tail must be one of ('hold', 'zero'), got '%s'", tail);
        return -1;
    }
    if (strcmp(qr, "householder") == 0) p->geqrf = NULL;
    else if (strcmp(qr, "lapack") == 0) p->geqrf = lapack_dgeqrf;
    else {
        PyErr_Format(parameter_error, "qr must be 'householder' or 'lapack', got '%s'", qr);
        return -1;
    }
    p->d = (ric_dims){nx, nu, ny, n, n_o, n_u, tail_code};
    p->moves = first_only ? 1 : n;
    p->qy = penalization("qy", p->arr[5], n, ny, 0);
    if (p->qy == NULL) return -1;
    p->qu = penalization("qu", p->arr[6], n_u, nu, 1);
    return p->qu == NULL ? -1 : 0;
}

static int problem_solve(const problem *p, double *u, double *work) {
    const int rc = ric_solve(&p->d, PyArray_DATA(p->arr[0]), PyArray_DATA(p->arr[1]), PyArray_DATA(p->arr[2]),
                             PyArray_DATA(p->arr[3]), PyArray_DATA(p->arr[4]), p->qy, p->qu, p->moves, u, work,
                             p->geqrf);
    if (rc == RIC_OK) return 0;
    if (rc == RIC_NONFINITE) PyErr_SetString(numerical_error, "solve_criterion_riccati: the recursion overflowed (non-finite moves)");
    else if (rc == RIC_LAPACK) PyErr_SetString(numerical_error, "solve_criterion_riccati: LAPACK dgeqrf failed");
    else PyErr_SetString(parameter_error, "solve_criterion_riccati: sizes or horizons out of range");
    return -1;
}

static double seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* --------------------------------------------------------------------------- functions */
static char *solve_kw[] = {"a", "b", "c", "x", "w", "qy", "qu", "n_o", "n_u", "tail", "first_only", "qr", NULL};
static char *time_kw[] = {"a", "b", "c", "x", "w", "qy", "qu", "n_o", "n_u", "tail", "first_only", "qr", "repeats",
                          NULL};

/* solve(...) or, with repeats > 0, the seconds of each of `repeats` calls (time_solve). */
static PyObject *solve_common(PyObject *args, PyObject *kwargs, int timed) {
    PyObject *obj[7];
    int n_o, n_u, first_only = 0, repeats = 0;
    const char *tail = "hold", *qr = "householder";
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, timed ? "OOOOOOOii|spsi" : "OOOOOOOii|sps", timed ? time_kw : solve_kw, &obj[0],
                                     &obj[1], &obj[2], &obj[3], &obj[4], &obj[5], &obj[6], &n_o, &n_u, &tail,
                                     &first_only, &qr, &repeats))
        return NULL;
    if (timed && repeats < 1) {
        PyErr_SetString(parameter_error, "time_solve: repeats must be >= 1");
        return NULL;
    }
    problem p;
    if (problem_parse(&p, obj, n_o, n_u, tail, first_only, qr) < 0) {
        problem_free(&p);
        return NULL;
    }
    double *work = PyMem_Malloc(ric_workspace_size(&p.d) * sizeof(double));
    npy_intp len = (npy_intp)p.moves * p.d.nu, reps = repeats;
    PyObject *out = work != NULL ? PyArray_SimpleNew(1, timed ? &reps : &len, NPY_DOUBLE) : PyErr_NoMemory();
    double *u = out != NULL ? PyMem_Malloc((size_t)len * sizeof(double)) : NULL;
    if (out != NULL && u == NULL) Py_CLEAR(out);
    for (int r = 0; out != NULL && r < (timed ? repeats : 1); r++) {
        const double t0 = seconds();
        if (problem_solve(&p, u, work) < 0) Py_CLEAR(out);
        else if (timed) ((double *)PyArray_DATA((PyArrayObject *)out))[r] = seconds() - t0;
    }
    if (out != NULL && !timed) memcpy(PyArray_DATA((PyArrayObject *)out), u, (size_t)len * sizeof(double));
    PyMem_Free(u);
    PyMem_Free(work);
    problem_free(&p);
    return out;
}

static PyObject *solve(PyObject *self, PyObject *args, PyObject *kwargs) { return solve_common(args, kwargs, 0); }
static PyObject *time_solve(PyObject *self, PyObject *args, PyObject *kwargs) { return solve_common(args, kwargs, 1); }

/* time_geqrf(m, repeats): seconds of each bare dgeqrf call on a fresh copy of the matrix m. */
static PyObject *time_geqrf(PyObject *self, PyObject *args) {
    PyObject *obj;
    int repeats;
    if (!PyArg_ParseTuple(args, "Oi", &obj, &repeats)) return NULL;
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, 2, 2, NPY_ARRAY_FARRAY_RO);
    if (a == NULL) return NULL;
    if (repeats < 1) {
        Py_DECREF(a);
        PyErr_SetString(parameter_error, "time_geqrf: repeats must be >= 1");
        return NULL;
    }
    int m = (int)PyArray_DIM(a, 0), n = (int)PyArray_DIM(a, 1), lwork = -1, info = 0;
    double query = 0.0, tau_q = 0.0;
    lapack_dgeqrf(&m, &n, (double *)PyArray_DATA(a), &m, &tau_q, &query, &lwork, &info);
    lwork = (int)query > n ? (int)query : n;
    const size_t size = (size_t)m * n;
    double *copy = PyMem_Malloc((size + (size_t)n + (size_t)lwork) * sizeof(double));
    npy_intp reps = repeats;
    PyObject *out = copy != NULL ? PyArray_SimpleNew(1, &reps, NPY_DOUBLE) : PyErr_NoMemory();
    for (int r = 0; out != NULL && r < repeats; r++) {
        memcpy(copy, PyArray_DATA(a), size * sizeof(double));
        const double t0 = seconds();
        lapack_dgeqrf(&m, &n, copy, &m, copy + size, copy + size + n, &lwork, &info);
        ((double *)PyArray_DATA((PyArrayObject *)out))[r] = seconds() - t0;
    }
    PyMem_Free(copy);
    Py_DECREF(a);
    return out;
}

static PyMethodDef methods[] = {
    {"solve", (PyCFunction)(void (*)(void))solve, METH_VARARGS | METH_KEYWORDS,
     "solve(a, b, c, x, w, qy, qu, n_o, n_u, tail='hold', first_only=False, qr='householder') -> U (N*nu,) "
     "or u(k) (nu,): criterion (17)-(19) by the square-root Riccati recursion of _riccati.h; qr='lapack' "
     "factorises the stages with LAPACK dgeqrf."},
    {"time_solve", (PyCFunction)(void (*)(void))time_solve, METH_VARARGS | METH_KEYWORDS,
     "time_solve(a, b, c, x, w, qy, qu, n_o, n_u, tail='hold', first_only=False, qr='householder', repeats=1) "
     "-> ndarray [s]: each of `repeats` calls of ric_solve, timed in C around the call alone."},
    {"time_geqrf", (PyCFunction)time_geqrf, METH_VARARGS,
     "time_geqrf(m, repeats) -> ndarray [s]: each bare LAPACK dgeqrf call on a copy of m."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef riccati_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.controllers._riccati",
    "Square-root Riccati solver of criterion (17)-(19) (sliding_star/_riccati.h), wrapped for tests and "
    "benchmarks.", -1, methods,
};

PyMODINIT_FUNC PyInit__riccati(void) {
    import_array();
    if (load_imports() < 0) return NULL;
    return PyModule_Create(&riccati_module);
}
