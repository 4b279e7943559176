/*
 * sliding_star.controllers._generic_kernels: the compiled GPC and PSD steps of any robot's generic model
 * (k platform coordinates, nu drives), on the compiled generic model's C
 * (sliding_star/model/_mjcf_*.h: its loop closure, terms and MuJoCo calls; the GPC takes a
 * sliding_star.model._mjcf_kernels.Model object).
 *
 *   GenericPSD.control, .step_feedforward
 *                       <- controllers.psd.PSD (backward difference), with the gravity compensation
 *                          of controllers.gravity or the feedforward of controllers.psd_ff
 *   GenericGPC.control  <- controllers.gpc_controller.GPC._fast_step with the state estimate of
 *                          controllers.velocity (GPC._virtual_history): the model acceleration
 *                          of the estimate (4)-(5), the difference linearization (7)-(9) from one
 *                          loop closure, the ZOH model (10) or (14) by the power series of
 *                          controllers.generic_step, the delayed state (controllers.delay),
 *                          criterion (17)-(19) by the square-root Riccati recursion (_riccati.h
 *                          = controllers.riccati) and the distribution (6) by the normal
 *                          equations (generic_step.solve_normal)
 *
 * The same model calls in the same order as the Python step (the compiled model's evaluate and
 * acceleration), so the model's numbers are the same bit for bit; the linear algebra is plain
 * loops where the Python step calls BLAS: the forces agree to rounding (tests/test_generic_kernels.py,
 * 1e-9 in closed loops). A step never raises for a numerical reason: control() returns None
 * where the Python step must run it (the series radius exceeded, a loop that does not close, a
 * singular matrix, a non-finite value), after the state estimate, and False where the model
 * cannot be evaluated at the reading at all (nothing changed).
 *
 * MuJoCo's functions and SciPy's LAPACK are taken at import from the library the mujoco package
 * loaded (_mjcf_api.h, as the model's kernel takes them); the module refuses to import where the
 * compiled generic model is not available (sliding_star.model.mjcf_compiled.kernels is None).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <string.h>

#include "_arrays.h"       /* sliding_star/model/ */
#include "_mjcf_api.h"     /* sliding_star/model/ */
#include "_mjcf_closure.h" /* sliding_star/model/ */
#include "_mjcf_terms.h"   /* sliding_star/model/ */
#include "_riccati.h"
#include "_estimate.h"
#include "_generic_step.h"

/* The compiled generic model's type (sliding_star.model._mjcf_kernels.Model), taken at import. */
static PyTypeObject *MjcfModelType = NULL;

typedef struct {
    PyObject_HEAD
    MjcfModel *model;
    int k, nd, nu, nx, incremental, drives, n, n_o, n_u, tail, ready;
    double ts, eps;
    double *ric_qy, *ric_qu, *ric_work, *wbuf, *amat, *bmat, *cmat, *last_s;
    int has_last; /* whether last_s holds the configuration of the last step (the loop closure's guess) */
    double table[GS_BLOCKS * (GS_MAX_ORDER + 1)];
    double powers[(GS_MAX_ORDER + 1) * EST_MAX_N * EST_MAX_N];
    Estimate est;
} GenericGPCObject;

static void GenericGPC_free(GenericGPCObject *self) {
    double **bufs[] = {&self->ric_qy, &self->ric_qu, &self->ric_work, &self->wbuf, &self->amat, &self->bmat,
                       &self->cmat, &self->last_s};
    for (size_t i = 0; i < sizeof(bufs) / sizeof(bufs[0]); i++) {
        PyMem_Free(*bufs[i]);
        *bufs[i] = NULL;
    }
}

static void GenericGPC_dealloc(GenericGPCObject *self) {
    Py_XDECREF(self->model);
    GenericGPC_free(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* The buffers of one configuration: 0, or -1 with MemoryError set. */
static int GenericGPC_alloc(GenericGPCObject *self, const double *qy, const double *qu) {
    const int k = self->k, nu = self->nu, nx = self->nx, n = self->n;
    const ric_dims d = {nx, nu, k, n, self->n_o, self->n_u, self->tail};
    GenericGPC_free(self);
    self->ric_qy = PyMem_Calloc((size_t)n * k, sizeof(double));
    self->ric_qu = PyMem_Calloc((size_t)self->n_u * nu, sizeof(double));
    self->ric_work = PyMem_Calloc(ric_workspace_size(&d), sizeof(double));
    self->wbuf = PyMem_Calloc((size_t)n * k, sizeof(double));
    self->amat = PyMem_Calloc((size_t)nx * nx, sizeof(double));
    self->bmat = PyMem_Calloc((size_t)nx * nu, sizeof(double));
    self->cmat = PyMem_Calloc((size_t)k * nx, sizeof(double));
    self->last_s = PyMem_Calloc((size_t)self->model->nv, sizeof(double));
    if (!self->ric_qy || !self->ric_qu || !self->ric_work || !self->wbuf || !self->amat || !self->bmat ||
        !self->cmat || !self->last_s) {
        PyErr_NoMemory();
        return -1;
    }
    for (int j = 0; j < n; j++) /* the weights per output and per input, at every step of the horizons */
        for (int r = 0; r < k; r++) self->ric_qy[j * k + r] = qy[r];
    for (int j = 0; j < self->n_u; j++)
        for (int c = 0; c < nu; c++) self->ric_qu[j * nu + c] = qu[c];
    for (int r = 0; r < k; r++) self->cmat[r * nx + r] = 1.0; /* y = C X, C = [I 0] */
    gs_table(self->incremental, self->ts, self->table);
    return 0;
}

/* GenericGPC(model, nu, incremental, drives, n, n_o, n_u, tail, ts, eps, qy, qu, velocity, gain,
 * force_limit). Long: one argument each, checked in order. */
static int GenericGPC_init(GenericGPCObject *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"model", "nu", "incremental", "drives", "n", "n_o", "n_u", "tail", "ts", "eps", "qy",
                             "qu", "velocity", "gain", "force_limit", NULL};
    PyObject *model, *qy_obj, *qu_obj, *gain_obj, *limit_obj;
    int velocity;
    self->ready = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!ippiiiiddOOiOO", kwlist, MjcfModelType, &model, &self->nu,
                                     &self->incremental, &self->drives, &self->n, &self->n_o, &self->n_u, &self->tail,
                                     &self->ts, &self->eps, &qy_obj, &qu_obj, &velocity, &gain_obj, &limit_obj))
        return -1;
    MjcfModel *o = (MjcfModel *)model;
    if (o->pool == NULL) {
        PyErr_SetString(PyExc_ValueError, "GenericGPC: the compiled model is not initialised");
        return -1;
    }
    self->k = o->k, self->nd = o->nu;
    self->nx = self->incremental ? 3 * o->k : 2 * o->k;
    const int k = self->k, nu = self->nu, nd = self->nd;
    const ric_dims d = {self->nx, nu, k, self->n, self->n_o, self->n_u, self->tail};
    if (k > EST_MAX_N || nd > EST_MAX_INPUTS || nu != (self->drives ? nd : k) || ric_check_dims(&d) != RIC_OK ||
        !(self->ts > 0.0) || !(self->eps > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "GenericGPC: sizes, horizons, tail, ts or eps out of range");
        return -1;
    }
    double qy[EST_MAX_N], qu[EST_MAX_INPUTS], gain[2] = {0.0, 0.0}, limit[EST_MAX_INPUTS];
    if (read_vector(qy_obj, qy, k, "qy") < 0 || read_vector(qu_obj, qu, nu, "qu") < 0 ||
        read_vector(limit_obj, limit, nd, "force_limit") < 0 ||
        (gain_obj != Py_None && read_vector(gain_obj, gain, 2, "gain") < 0))
        return -1;
    for (int c = 0; c < nu; c++)
        if (!(qu[c] > 0.0) || !isfinite(qu[c])) {
            PyErr_SetString(PyExc_ValueError, "GenericGPC needs every qu > 0 (the Riccati recursion)");
            return -1;
        }
    if (est_init(&self->est, velocity, k, nd, self->ts, gain, limit) < 0) {
        PyErr_SetString(PyExc_ValueError, "GenericGPC: velocity must be an index of controllers.velocity.ESTIMATES");
        return -1;
    }
    Py_INCREF(model);
    Py_XSETREF(self->model, o);
    if (GenericGPC_alloc(self, qy, qu) < 0) return -1;
    self->has_last = 0;
    self->ready = 1;
    return 0;
}

/* The inputs of one step. */
typedef struct {
    double y[EST_MAX_N];
    double mask[EST_MAX_INPUTS];
    int masked;
    double *action; /* u(k-1) of the incremental GPC (nu,), updated in place, or NULL */
    const double *past;
    int past_rows;
    int age;
} GenericInput;

/* control()'s arguments (y, w, action, age, past, mask) into `in` and self->wbuf: 0, or -1 with an error set. */
static int parse_control(GenericGPCObject *self, PyObject *const *args, Py_ssize_t nargs, GenericInput *in) {
    const int k = self->k, n = self->n, nu = self->nu, nd = self->nd;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "control(y, w, action, age, past, mask) takes 6 arguments");
        return -1;
    }
    if (!self->ready) {
        PyErr_SetString(PyExc_RuntimeError, "GenericGPC used before a successful __init__");
        return -1;
    }
    if (read_vector(args[0], in->y, k, "y") < 0) return -1;
    PyArrayObject *w = (PyArrayObject *)args[1];
    if (!PyArray_Check(args[1]) || PyArray_TYPE(w) != NPY_DOUBLE || PyArray_NDIM(w) != 2 || PyArray_DIM(w, 0) != n ||
        PyArray_DIM(w, 1) != k) {
        PyErr_Format(PyExc_TypeError, "w must be a float64 array of shape (%d, %d)", n, k);
        return -1;
    }
    const char *base = PyArray_BYTES(w);
    for (int j = 0; j < n; j++)
        for (int r = 0; r < k; r++)
            self->wbuf[j * k + r] = *(const double *)(base + j * PyArray_STRIDE(w, 0) + r * PyArray_STRIDE(w, 1));
    in->action = NULL;
    if (self->incremental && (in->action = contiguous_doubles(args[2], nu, "action")) == NULL) return -1;
    const long age = PyLong_AsLong(args[3]);
    if (age == -1 && PyErr_Occurred()) return -1;
    if (age < 0 || age > EST_MAX_DELAY) {
        PyErr_Format(PyExc_ValueError, "age must be in [0, %d], got %ld", EST_MAX_DELAY, age);
        return -1;
    }
    in->age = (int)age;
    in->past = NULL;
    in->past_rows = 0;
    if (args[4] != Py_None) {
        PyArrayObject *po = (PyArrayObject *)args[4];
        if (!PyArray_Check(args[4]) || PyArray_TYPE(po) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(po) ||
            PyArray_NDIM(po) != 2 || PyArray_DIM(po, 1) != nu || PyArray_DIM(po, 0) > EST_MAX_DELAY) {
            PyErr_Format(PyExc_TypeError, "past must be a C-contiguous float64 array of shape (d, %d), d <= %d", nu,
                         EST_MAX_DELAY);
            return -1;
        }
        in->past = (const double *)PyArray_DATA(po);
        in->past_rows = (int)PyArray_DIM(po, 0);
    }
    in->masked = args[5] != Py_None;
    if (in->masked && read_vector(args[5], in->mask, nd, "mask") < 0) return -1;
    return 0;
}

#include "_generic_control.h"
#include "_generic_psd.h"

MJ_GUARDED(guarded_GenericGPC_control, GenericGPC_control)

static PyMethodDef GenericGPC_methods[] = {
    {"control", (PyCFunction)(void (*)(void))guarded_GenericGPC_control, METH_FASTCALL,
     "control(y, w, action, age, past, mask) -> (u (nd,), designed (nu,)), None or False: the state "
     "estimate and the generic GPC step."},
    {"applied", (PyCFunction)(void (*)(void))GenericGPC_applied, METH_FASTCALL,
     "applied(u, s): the inputs (nd,) of a step the Python ran and the joint coordinates (nv,) of its evaluation."},
    {"history", (PyCFunction)GenericGPC_history, METH_NOARGS,
     "history() -> list of the past positions (k,) of the last reading's backward differences."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject GenericGPCType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.controllers._generic_kernels.GenericGPC",
    .tp_doc = PyDoc_STR("GenericGPC(model, nu, incremental, drives, n, n_o, n_u, tail, ts, eps, qy, qu, velocity, "
                        "gain, force_limit): the GPC step of controllers.gpc_controller.GPC on a compiled generic "
                        "model (_mjcf_kernels.Model), compiled (nu: designed inputs, k or the drives; drives: "
                        "design the drive inputs; tail 0 hold, 1 zero; qy (k,), qu (nu,): the square-root "
                        "weights per output and per input; velocity: an index of controllers.velocity.ESTIMATES; "
                        "gain: the observer's L (2,) or None; force_limit: the drive limits (nd,))."),
    .tp_basicsize = sizeof(GenericGPCObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)GenericGPC_init,
    .tp_dealloc = (destructor)GenericGPC_dealloc,
    .tp_methods = GenericGPC_methods,
};

/* MuJoCo's functions and the compiled model's type from sliding_star.model.mjcf_compiled (its
 * library path, its kernels): 0, or -1 with ImportError set where the compiled model is missing. */
static int load_model_kernels(void) {
    PyObject *mc = PyImport_ImportModule("sliding_star.model.mjcf_compiled");
    if (mc == NULL) return -1;
    PyObject *kern = PyObject_GetAttrString(mc, "kernels");
    PyObject *path = kern != NULL && kern != Py_None ? PyObject_CallMethod(mc, "library_path", NULL) : NULL;
    int rc = -1;
    if (kern == Py_None || (path != NULL && path == Py_None)) {
        PyObject *why = PyObject_GetAttrString(mc, "missing");
        PyErr_Format(PyExc_ImportError, "the compiled generic model is not available (%S)", why != NULL ? why : Py_None);
        Py_XDECREF(why);
    } else if (path != NULL) {
        PyObject *text = PyObject_Str(path);
        PyObject *loaded = text != NULL ? load_api(NULL, text) : NULL;
        PyObject *type = loaded != NULL ? PyObject_GetAttrString(kern, "Model") : NULL;
        if (type != NULL && PyType_Check(type)) {
            MjcfModelType = (PyTypeObject *)type; /* kept for the module's lifetime */
            rc = 0;
        } else if (type != NULL) {
            Py_DECREF(type);
            PyErr_SetString(PyExc_ImportError, "sliding_star.model._mjcf_kernels.Model is not a type");
        }
        Py_XDECREF(loaded);
        Py_XDECREF(text);
    }
    Py_XDECREF(path);
    Py_XDECREF(kern);
    Py_DECREF(mc);
    return rc;
}

static struct PyModuleDef generic_kernels_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.controllers._generic_kernels",
    "The compiled GPC and PSD steps of any robot's generic model.", -1, NULL,
};

PyMODINIT_FUNC PyInit__generic_kernels(void) {
    import_array();
    if (load_model_kernels() < 0) return NULL;
    PyTypeObject *types[] = {&GenericGPCType, &GenericPSDType};
    const char *names[] = {"GenericGPC", "GenericPSD"};
    return module_with_types(&generic_kernels_module, types, names, 2);
}
