/* Conversions between numpy arrays and C arrays, shared by the model's and the controllers'
 * compiled kernels (each includes it once; the helpers not every kernel calls are static inline,
 * so that one leaving them unused compiles without a warning). */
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
static inline int read_flat(PyObject *obj, double *out, npy_intp n, const char *what) {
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
static inline double *contiguous_doubles(PyObject *obj, npy_intp size, const char *what) {
    if (!PyArray_Check(obj) || PyArray_TYPE((PyArrayObject *)obj) != NPY_DOUBLE ||
        !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) || PyArray_SIZE((PyArrayObject *)obj) != size) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 array of %zd elements", what,
                     (Py_ssize_t)size);
        return NULL;
    }
    return (double *)PyArray_DATA((PyArrayObject *)obj);
}

static inline PyObject *new_vector(const double *v, npy_intp n) {
    PyObject *a = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (a != NULL) memcpy(PyArray_DATA((PyArrayObject *)a), v, (size_t)n * sizeof(double));
    return a;
}

static inline int parse_doubles(PyObject *seq, double *out, Py_ssize_t n, const char *what) {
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


/* ------------------------------------------------------------------------------ module */
/* The module of def with n types, each made ready and added under its name: the module, or
 * NULL with the Python error set (what every extension's PyInit returns). */
static PyObject *module_with_types(PyModuleDef *def, PyTypeObject *const *types, const char *const *names, int n) {
    for (int i = 0; i < n; i++)
        if (PyType_Ready(types[i]) < 0) return NULL;
    PyObject *mod = PyModule_Create(def);
    if (mod == NULL) return NULL;
    for (int i = 0; i < n; i++) {
        Py_INCREF(types[i]);
        if (PyModule_AddObject(mod, names[i], (PyObject *)types[i]) < 0) {
            Py_DECREF(types[i]);
            Py_DECREF(mod);
            return NULL;
        }
    }
    return mod;
}
