/*
 * sliding_star.controllers._kernels: the compiled implementations of the PSD and the GPC step (the
 * model they evaluate is the model's own C, sliding_star/model/_model_terms.h, and the GPC takes
 * a compiled model of sliding_star.model._kernels).
 *
 * Each kernel computes, in closed form and on fixed structures, what a readable reference in
 * the Python package computes with numpy and SciPy:
 *
 *   PSD.step                                      <- controllers.psd.PSD (backend "reference")
 *   GPC.step                                      <- controllers.gpc_controller.GPC (backend
 *                                                    "reference"): the difference linearization
 *                                                    (7)-(9), the ZOH model (10) / (14) by the
 *                                                    series of controllers.predictor, the delayed
 *                                                    state (controllers.delay), criterion (17)-(19)
 *                                                    by the square-root Riccati recursion
 *                                                    (_riccati.h = controllers.riccati; the
 *                                                    reference solves the stacked QR of (19)), and
 *                                                    with bounds, if the Riccati moves leave the box,
 *                                                    the stacked system (19) from the prediction
 *                                                    (11)-(12) and the dual active-set QP (_qp.h =
 *                                                    controllers.qp) on its QR; the distribution (6)
 *
 * tests/test_kernels.py compares each kernel with its reference (1e-12 relative per
 * evaluation) and tests/test_fast_path.py the compiled controllers with the reference ones in
 * closed loops (1e-9). A kernel never raises for a numerical reason: it returns None where it
 * cannot give the reference's answer (a point out of reach, a non-finite value, the series
 * radius of the closed-form prediction exceeded, a possibly rank-deficient stacked system, a QP
 * without optimum), and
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

/* The parts, each one job, in dependency order (one translation unit: every function static). */
#include "_riccati.h"
#include "_qp.h"
#include "_scipy_lapack.h"
#include "_lapack_qr.h"
#include "_estimate.h"
#include "_arrays.h"      /* sliding_star/model/ */
#include "_model_terms.h" /* sliding_star/model/ */
/* The compiled model's type (sliding_star.model._kernels.Model), taken at import: the GPC takes
 * one of its objects, whose layout is _model_terms.h's ModelObject. */
static PyTypeObject *ModelTypePtr = NULL;
#define ModelType (*ModelTypePtr)
#include "_kernels_psd.h"
#include "_kernels_gpc_object.h"
#include "_kernels_prediction.h"
#include "_kernels_criterion.h"
#include "_kernels_gpc_step.h"

/* ================================================================================ module */
static struct PyModuleDef kernels_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.controllers._kernels",
    "Compiled implementations of the PSD and the GPC step.", -1, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    import_array();
    if (load_lapack() < 0) return NULL;
    PyObject *model_module = PyImport_ImportModule("sliding_star.model._kernels");
    if (model_module == NULL) return NULL;
    PyObject *model_type = PyObject_GetAttrString(model_module, "Model");
    Py_DECREF(model_module);
    if (model_type == NULL) return NULL;
    if (!PyType_Check(model_type)) {
        Py_DECREF(model_type);
        PyErr_SetString(PyExc_ImportError, "sliding_star.model._kernels.Model is not a type");
        return NULL;
    }
    ModelTypePtr = (PyTypeObject *)model_type; /* kept for the module's lifetime */
    PyTypeObject *types[] = {&PSDType, &GPCType};
    const char *names[] = {"PSD", "GPC"};
    return module_with_types(&kernels_module, types, names, 2);
}
