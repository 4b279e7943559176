/*
 * sliding_star.model._kernels: the compiled robot model of Sliding Star and its platform sensor.
 *
 * Each kernel computes, in closed form and on fixed structures, what a readable reference in
 * the Python package computes with numpy:
 *
 *   Model.evaluate / gravity / inverse_kinematics <- sliding_star.model.closed_form.RobotModel (eqs. (1)-(6))
 *   ForwardKinematics                             <- sliding_star.model.kinematics.forward_kinematics
 *
 * tests/test_kernels.py compares each kernel with its reference (1e-12 relative per evaluation).
 * A kernel never raises for a numerical reason: it returns None where it cannot give the
 * reference's answer (a point out of reach, a non-finite value), and the caller then runs the
 * reference. The controllers' kernels (sliding_star.controllers._kernels) include the same
 * _model_terms.h and take this module's Model objects.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <string.h>

#include "_arrays.h"
#include "_model_terms.h"
#include "_model_types.h"

static struct PyModuleDef model_kernels_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.model._kernels",
    "Compiled implementations of Sliding Star's model (2)-(6) and its platform sensor.", -1, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    import_array();
    PyTypeObject *types[] = {&ModelType, &FKType};
    const char *names[] = {"Model", "ForwardKinematics"};
    return module_with_types(&model_kernels_module, types, names, 2);
}
