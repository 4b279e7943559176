/* One LAPACK routine of SciPy's (scipy.linalg.cython_lapack), found at import through the
 * capsules SciPy exports, so that no extension links LAPACK at build time. Needs Python.h. */
#ifndef SLIDING_STAR_SCIPY_LAPACK_H
#define SLIDING_STAR_SCIPY_LAPACK_H

/* The function pointer of LAPACK routine `name` (e.g. "dgeqrf"), or NULL with ImportError set. */
static void *scipy_lapack_function(const char *name) {
    PyObject *mod = PyImport_ImportModule("scipy.linalg.cython_lapack");
    if (mod == NULL) return NULL;
    PyObject *capi = PyObject_GetAttrString(mod, "__pyx_capi__");
    Py_DECREF(mod);
    if (capi == NULL) return NULL;
    PyObject *cap = PyDict_GetItemString(capi, name); /* borrowed */
    void *fn = NULL;
    if (cap == NULL)
        PyErr_Format(PyExc_ImportError, "scipy.linalg.cython_lapack has no %s", name);
    else
        fn = PyCapsule_GetPointer(cap, PyCapsule_GetName(cap));
    Py_DECREF(capi);
    return fn;
}

#endif
