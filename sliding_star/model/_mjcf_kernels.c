/*
 * sliding_star.model._mjcf_kernels: the compiled model in independent coordinates of any
 * closed-loop MJCF, eqs. (1)-(6) of "Predictive Control of Redundant Parallel Robots and
 * Trajectory Planning", calling MuJoCo's C functions directly (the library the mujoco package
 * loaded; _mjcf_api.h) on the model and data of the Python objects (their `_address`).
 *
 *   Model.evaluate      <- GenericModel.evaluate (loop closure, (2)-(5) at several velocities)
 *   Model.acceleration  <- GenericModel.acceleration ((4)-(5) under drive inputs)
 *   Model.forward       <- GenericModel.forward_configuration (the loops closed from the drives)
 *
 * Each call is one C call doing what the Python reference (sliding_star.model.mjcf_model,
 * closure.py) does, in the same order, with the same LAPACK routines (SciPy's) and the same
 * warm starts: the results agree to rounding (tests/test_mjcf_kernels.py: 1e-12 relative).
 * A kernel never raises for a numerical reason: it returns None where the reference would
 * raise or where its input is not what it expects, and the caller then runs the reference.
 * The Python wrapper (sliding_star.model.mjcf_compiled) builds a Model only for the models it
 * handles: loops closed by <connect>, <weld> or <joint> equalities (Phi_s' s' from the connected
 * points' accelerations where every loop is a connect, else by differences of MuJoCo's Phi_s),
 * as many kept rows as other coordinates, a dense constraint Jacobian.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <string.h>

#include "_arrays.h"
#include "_mjcf_api.h"
#include "_mjcf_closure.h"
#include "_mjcf_terms.h"

/* Read exactly n finite doubles from a vector-like object into out: 0, or -1 (no error left set). */
static int input_vector(PyObject *obj, double *out, int n) {
    if (read_vector(obj, out, n, "input") < 0) {
        PyErr_Clear();
        return -1;
    }
    for (int i = 0; i < n; i++)
        if (!isfinite(out[i])) return -1;
    return 0;
}

/* An int array argument of `n` entries (n < 0: any length, returned in *count) as a new C array. */
static int *int_array(PyObject *obj, int n, int *count, const char *what) {
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_INT, 1, 1, NPY_ARRAY_CARRAY_RO | NPY_ARRAY_FORCECAST);
    if (a == NULL) return NULL;
    int size = (int)PyArray_DIM(a, 0);
    if (n >= 0 && size != n) {
        PyErr_Format(PyExc_ValueError, "%s must have %d entries, got %d", what, n, size);
        Py_DECREF(a);
        return NULL;
    }
    int *out = malloc((size_t)(size > 0 ? size : 1) * sizeof(int));
    if (out != NULL) memcpy(out, PyArray_DATA(a), (size_t)size * sizeof(int));
    Py_DECREF(a);
    if (count != NULL) *count = size;
    return out;
}

static void *address(PyObject *obj) {
    PyObject *a = PyObject_GetAttrString(obj, "_address");
    if (a == NULL) return NULL;
    void *p = PyLong_AsVoidPtr(a);
    Py_DECREF(a);
    return p;
}

/* Point the object's double arrays into `base` (NULL: only count): the number of doubles. */
static size_t carve(MjcfModel *o, double *base) {
    const int nv = o->nv, k = o->k, nu = o->nu, nm = o->nm, no = o->no, np = o->np, nf = o->nf;
    size_t at = 0;
#define TAKE(ptr, n) ((ptr) = base != NULL ? base + at : NULL, at += (size_t)(n))
    for (int i = 0; i <= o->keep; i++) {
        Point *p = &o->pool[i];
        TAKE(p->y, k); TAKE(p->s, nv); TAKE(p->r, nv * k); TAKE(p->inverse, no * no); TAKE(p->rest, nv);
        TAKE(p->lever, 3 * np); TAKE(p->rdot_map, nm * k); TAKE(p->reduced_mass, k * k); TAKE(p->gravity, k);
        TAKE(p->drive_map, k * nu);
    }
    TAKE(o->guess, nv); TAKE(o->phi_o, nm * no); TAKE(o->phi_y, nm * k); TAKE(o->res, nm + nv); TAKE(o->x, no * k);
    TAKE(o->full_m, nv * nv); TAKE(o->mr, nv * k); TAKE(o->g_r, nv); TAKE(o->forces, nv); TAKE(o->sd, nv);
    TAKE(o->acc, 3 * np); TAKE(o->phi_dot, nm); TAKE(o->work, 64 * nv + nu * k); TAKE(o->fk_phi, nm * nv);
    TAKE(o->fk_lhs, nf * nv); TAKE(o->fk_lu, nf * nf); TAKE(o->fk_rhs, nf + 1); TAKE(o->fk_gain_rhs, nf * nu);
    TAKE(o->fk_gain, nv * nu); TAKE(o->fk_gain_new, nv * nu); TAKE(o->fk_s, nv); TAKE(o->fk_q, nu);
    TAKE(o->home, nv); TAKE(o->shifted, nv); TAKE(o->dphi_one, nm * nv); TAKE(o->dphi_two, nm * nv);
#undef TAKE
    return at;
}

/* The object's arrays in two blocks (doubles, ints): 0 or -1 (MemoryError). */
static int allocate(MjcfModel *o) {
    o->pool = calloc((size_t)o->keep + 1, sizeof(Point));
    o->recent = calloc((size_t)o->keep + 1, sizeof(int));
    o->ints = calloc((size_t)(2 * o->nv + 8), sizeof(int));
    if (o->pool == NULL || o->recent == NULL || o->ints == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    o->doubles = calloc(carve(o, NULL) + 1, sizeof(double));
    if (o->doubles == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    carve(o, o->doubles);
    o->piv = o->ints;
    o->fk_piv = o->ints + o->nv + 4;
    return 0;
}

/* The other (non-platform) and free (non-drive) coordinates, in order. */
static int complements(MjcfModel *o) {
    int nv = o->nv;
    o->other = malloc((size_t)nv * sizeof(int));
    o->free_ = malloc((size_t)nv * sizeof(int));
    if (o->other == NULL || o->free_ == NULL) return -1;
    o->no = o->nf = 0;
    for (int i = 0; i < nv; i++) {
        int platform = 0, drive = 0;
        for (int c = 0; c < o->k; c++) platform |= o->platform[c] == i;
        for (int c = 0; c < o->nu; c++) drive |= o->drive[c] == i;
        if (!platform) o->other[o->no++] = i;
        if (!drive) o->free_[o->nf++] = i;
    }
    return 0;
}

static int check_indices(const int *v, int n, int limit, const char *what) {
    for (int i = 0; i < n; i++)
        if (v[i] < 0 || v[i] >= limit) {
            PyErr_Format(PyExc_ValueError, "%s index %d out of range [0, %d)", what, v[i], limit);
            return -1;
        }
    return 0;
}

/* Model(model, data, fk_data, evaluation_type, rows, platform, drive, bodies, sites, anchors,
 *       roots, site_first, site_second, ne, light, general, tolerances, counts, home).
 * Long: one argument each, checked and copied in order. */
static int Model_init(MjcfModel *o, PyObject *args, PyObject *kwds) {
    PyObject *model, *data, *fk, *etype, *rows, *platform, *drive, *bodies, *sites, *anchors, *roots, *sa, *sb, *home;
    int ne, light, general, max_newton, max_warm, keep;
    double tol[6];
    static char *kwlist[] = {"model", "data", "fk_data", "evaluation_type", "rows", "platform", "drive",
                             "bodies", "sites", "anchors", "roots", "site_first", "site_second", "ne", "light",
                             "general", "tolerances", "counts", "home", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOOOOOOOOOipp(dddddd)(iii)O", kwlist, &model, &data, &fk, &etype,
                                     &rows, &platform, &drive, &bodies, &sites, &anchors, &roots, &sa, &sb, &ne,
                                     &light, &general, &tol[0], &tol[1], &tol[2], &tol[3], &tol[4], &tol[5],
                                     &max_newton, &max_warm, &keep, &home))
        return -1;
    if (!api.ready) {
        PyErr_SetString(PyExc_RuntimeError, "load(path) MuJoCo's library first");
        return -1;
    }
    if (keep < 1 || keep > 63) {
        PyErr_SetString(PyExc_ValueError, "counts: keep must be in [1, 63]");
        return -1;
    }
    o->m = address(model);
    o->d = address(data);
    o->fk = address(fk);
    if (o->m == NULL || o->d == NULL || o->fk == NULL) return -1;
    Py_INCREF(model), Py_INCREF(data), Py_INCREF(fk), Py_INCREF(etype);
    o->model_obj = model, o->data_obj = data, o->fk_obj = fk, o->evaluation_type = etype;
    o->nv = o->m->nv, o->nu = o->m->nu, o->ne = ne, o->light = light, o->general = general;
    o->closure_tol = tol[0], o->step_tol = tol[1], o->warm_radius = tol[2], o->singular_gain = tol[3];
    o->miss_limit = tol[4], o->jacobian_step = tol[5];
    o->max_newton = max_newton, o->max_warm = max_warm, o->keep = keep;
    if ((o->rows = int_array(rows, -1, &o->nm, "rows")) == NULL ||
        (o->platform = int_array(platform, -1, &o->k, "platform")) == NULL ||
        (o->drive = int_array(drive, o->nu, NULL, "drive")) == NULL ||
        (o->body = int_array(bodies, -1, &o->np, "bodies")) == NULL ||
        (o->site = int_array(sites, o->np, NULL, "sites")) == NULL ||
        (o->root = int_array(roots, o->np, NULL, "roots")) == NULL)
        return -1;
    if (check_indices(o->rows, o->nm, ne, "row") < 0 || check_indices(o->platform, o->k, o->nv, "platform") < 0 ||
        check_indices(o->drive, o->nu, o->nv, "drive") < 0 || check_indices(o->body, o->np, o->m->nbody, "body") < 0 ||
        check_indices(o->root, o->np, o->m->nbody, "root") < 0)
        return -1;
    if (complements(o) < 0) {
        PyErr_NoMemory();
        return -1;
    }
    int beyond = 0; /* connected points (np > 0): two per <connect>, every equality a connect */
    for (int r = 0; r < o->nm; r++) beyond |= o->np > 0 && o->rows[r] / 3 >= o->np / 2;
    if (o->no != o->nm || (o->np > 0 && o->np != 2 * (ne / 3)) || o->k < 1 || o->k > MAX_OUTPUTS ||
        o->nu > MAX_DRIVES || o->nu > o->nv || beyond) {
        PyErr_SetString(PyExc_ValueError, "the compiled model needs as many kept rows as other coordinates "
                                          "and two connected points per <connect> (or none)");
        return -1;
    }
    o->sites = sa != Py_None;
    if (o->sites && ((o->site_a = int_array(sa, o->nm, NULL, "site_first")) == NULL ||
                     (o->site_b = int_array(sb, o->nm, NULL, "site_second")) == NULL))
        return -1;
    if (allocate(o) < 0) return -1;
    o->gear = malloc((size_t)(o->nu + 1) * sizeof(double));
    o->anchor = malloc((size_t)(3 * o->np + 1) * sizeof(double));
    if (o->gear == NULL || o->anchor == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (int c = 0; c < o->nu; c++) o->gear[c] = o->m->actuator_gear[6 * c]; /* T: the gear of each drive */
    if (read_flat(anchors, o->anchor, 3 * o->np, "anchors (P, 3)") < 0) return -1;
    if (read_flat(home, o->home, o->nv, "home (nv,)") < 0) return -1;
    o->here = -1;
    return 0;
}

static void Model_dealloc(MjcfModel *o) {
    Py_XDECREF(o->model_obj);
    Py_XDECREF(o->data_obj);
    Py_XDECREF(o->fk_obj);
    Py_XDECREF(o->evaluation_type);
    void *blocks[] = {o->rows, o->platform, o->drive, o->body, o->site, o->root, o->site_a, o->site_b, o->other,
                      o->free_, o->gear, o->anchor, o->doubles, o->ints, o->pool, o->recent};
    for (size_t i = 0; i < sizeof(blocks) / sizeof(blocks[0]); i++) free(blocks[i]);
    Py_TYPE(o)->tp_free((PyObject *)o);
}

#include "_mjcf_methods.h"

MJ_GUARDED(guarded_Model_evaluate, Model_evaluate)
MJ_GUARDED(guarded_Model_acceleration, Model_acceleration)
MJ_GUARDED(guarded_Model_forward, Model_forward)

static PyMethodDef Model_methods[] = {
    {"evaluate", (PyCFunction)(void (*)(void))guarded_Model_evaluate, METH_FASTCALL,
     "evaluate(y, velocities, guess=None): GenericModel.evaluate's PointEvaluation, or None."},
    {"acceleration", (PyCFunction)(void (*)(void))guarded_Model_acceleration, METH_FASTCALL,
     "acceleration(y, yd, u): GenericModel.acceleration's y'' (k,), or None."},
    {"forward", (PyCFunction)(void (*)(void))guarded_Model_forward, METH_FASTCALL,
     "forward(q, guess=None): GenericModel.forward_configuration's s (nv,), or None."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.model._mjcf_kernels.Model",
    .tp_basicsize = sizeof(MjcfModel),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The compiled generic model of one closed-loop MjModel (see the module docstring).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Model_init,
    .tp_dealloc = (destructor)Model_dealloc,
    .tp_methods = Model_methods,
};

static PyMethodDef module_methods[] = {
    {"load", load_api, METH_O, "load(path): take MuJoCo's functions from its library at path (and SciPy's LAPACK)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef mjcf_kernels_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.model._mjcf_kernels",
    "The compiled model (2)-(6) of any closed-loop MJCF on MuJoCo's C functions.", -1, module_methods,
};

PyMODINIT_FUNC PyInit__mjcf_kernels(void) {
    import_array();
    PyTypeObject *types[] = {&ModelType};
    const char *names[] = {"Model"};
    PyObject *mod = module_with_types(&mjcf_kernels_module, types, names, 1);
    if (mod == NULL) return NULL;
    if (PyModule_AddIntConstant(mod, "MUJOCO_VERSION", mjVERSION_HEADER) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
