/*
 * sliding_star.plant._plant_kernels: one control period of the plant in one C call.
 *
 *   Stepper.step  <- Plant.step (the drive inputs saturated, faults applied, the n_sub physics
 *                    steps held at them, the loop closure measured after each)
 *
 * The same computation as the Python loop of Plant.step, in the same order: per physics step
 * MuJoCo's mj_step, then mj_kinematics at the new state and the largest distance between the
 * two sites of any loop's <connect> (LoopGauge's fast path, the same floating-point operations),
 * or, where a loop is closed otherwise (a weld, a joint equality, a connect of body anchors),
 * MuJoCo's equality rows at that state and each loop's gap from them (its general path), so the
 * state and every number agree to the bit. MuJoCo's functions are taken from the library
 * the mujoco package has loaded (sliding_star/model/_mjcf_api.h, as the compiled generic model
 * does), on the model and data of the Python objects (their `_address`). Friction updated at
 * every physics step (Dahl, LuGre) stays in Python.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <string.h>

#include "_arrays.h"
#include "_mjcf_api.h"

typedef struct {
    PyObject_HEAD
    PyObject *model_obj, *data_obj; /* kept alive: the pointers below are theirs */
    const mjModel *m;
    mjData *d;
    int n_sub, nu, np, nr;
    int *site_a, *site_b; /* the two sites of each loop (np,) */
    int *rows;            /* otherwise each loop's (first row, rows, equality type) among efc_pos (nr, 3) */
    double *limit;        /* the drive limits (nu,) */
    double *u;            /* scratch (nu,) */
} Stepper;

static void *address(PyObject *obj) {
    PyObject *a = PyObject_GetAttrString(obj, "_address");
    if (a == NULL) return NULL;
    void *p = PyLong_AsVoidPtr(a);
    Py_DECREF(a);
    return p;
}

/* The sites of one side of the loops as a new C array of np entries (0 or -1 with an error set). */
static int read_sites(PyObject *obj, int **out, int *np, int nsite) {
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_INT, 1, 1, NPY_ARRAY_CARRAY_RO | NPY_ARRAY_FORCECAST);
    if (a == NULL) return -1;
    int n = (int)PyArray_DIM(a, 0);
    if (*np >= 0 && n != *np) {
        Py_DECREF(a);
        PyErr_SetString(PyExc_ValueError, "site_a and site_b must have as many entries");
        return -1;
    }
    *np = n;
    *out = malloc((size_t)(n > 0 ? n : 1) * sizeof(int));
    if (*out == NULL) {
        Py_DECREF(a);
        PyErr_NoMemory();
        return -1;
    }
    memcpy(*out, PyArray_DATA(a), (size_t)n * sizeof(int));
    Py_DECREF(a);
    for (int i = 0; i < n; i++)
        if ((*out)[i] < 0 || (*out)[i] >= nsite) {
            PyErr_Format(PyExc_ValueError, "site %d is not a site of the model", (*out)[i]);
            return -1;
        }
    return 0;
}

/* Each loop's (first row, number of rows, equality type) (nr, 3) as a new C array: 0, or -1 with
 * an error set. */
static int read_rows(PyObject *obj, Stepper *o) {
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_INT, 2, 2, NPY_ARRAY_CARRAY_RO | NPY_ARRAY_FORCECAST);
    if (a == NULL) return -1;
    int n = (int)PyArray_DIM(a, 0);
    if (PyArray_DIM(a, 1) != 3) {
        Py_DECREF(a);
        PyErr_SetString(PyExc_ValueError, "rows must be (loops, 3): first row, rows, equality type");
        return -1;
    }
    o->rows = malloc((size_t)(3 * n + 1) * sizeof(int));
    if (o->rows == NULL) {
        Py_DECREF(a);
        PyErr_NoMemory();
        return -1;
    }
    memcpy(o->rows, PyArray_DATA(a), (size_t)(3 * n) * sizeof(int));
    Py_DECREF(a);
    o->nr = n;
    for (int i = 0; i < n; i++)
        if (o->rows[3 * i] < 0 || o->rows[3 * i + 1] < 0) {
            PyErr_SetString(PyExc_ValueError, "rows: negative first row or count");
            return -1;
        }
    return 0;
}

/* Stepper(model, data, n_sub, site_a, site_b, limit, rows=None): the loop gap from the sites'
 * positions, or where `rows` is given from MuJoCo's equality rows (site_a, site_b then empty). */
static int Stepper_init(Stepper *o, PyObject *args, PyObject *kwds) {
    (void)kwds;
    PyObject *model, *data, *site_a, *site_b, *limit, *rows = Py_None;
    int n_sub;
    if (!api.ready) {
        PyErr_SetString(PyExc_RuntimeError, "load(path) MuJoCo's library first");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "OOiOOO|O", &model, &data, &n_sub, &site_a, &site_b, &limit, &rows)) return -1;
    if (n_sub < 1) {
        PyErr_SetString(PyExc_ValueError, "n_sub must be at least 1");
        return -1;
    }
    o->m = address(model);
    o->d = address(data);
    if (o->m == NULL || o->d == NULL) return -1;
    Py_INCREF(model);
    Py_INCREF(data);
    o->model_obj = model;
    o->data_obj = data;
    o->n_sub = n_sub;
    o->nu = o->m->nu;
    o->np = -1;
    if (read_sites(site_a, &o->site_a, &o->np, o->m->nsite) < 0) return -1;
    if (read_sites(site_b, &o->site_b, &o->np, o->m->nsite) < 0) return -1;
    if (rows != Py_None && read_rows(rows, o) < 0) return -1;
    o->limit = malloc((size_t)(o->nu + 1) * sizeof(double));
    o->u = malloc((size_t)(o->nu + 1) * sizeof(double));
    if (o->limit == NULL || o->u == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    return read_vector(limit, o->limit, o->nu, "limit");
}

/* The largest distance between the two sites of any loop at the current kinematics [m]
 * (LoopGauge.__call__'s fast path, the same operations). */
static double loop_gap(const Stepper *o) {
    const mjtNum *x = o->d->site_xpos;
    double worst = 0.0;
    for (int i = 0; i < o->np; i++) {
        const mjtNum *a = x + 3 * o->site_a[i], *b = x + 3 * o->site_b[i];
        double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
        double d = dx * dx + dy * dy + dz * dz;
        if (d > worst) worst = d;
    }
    return sqrt(worst);
}

/* The largest loop gap [m] (joint equalities: their residual) from MuJoCo's equality rows at the
 * current kinematics (LoopGauge.__call__'s general path, the same operations): the norm of a
 * connect's or weld's first three rows, the largest magnitude of another's. */
static double row_gap(const Stepper *o) {
    const mjModel *m = o->m;
    mjData *d = o->d;
    api.com_pos(m, d);
    api.make_constraint(m, d);
    const mjtNum *pos = d->efc_pos;
    double worst = 0.0;
    for (int i = 0; i < o->nr; i++) {
        int start = o->rows[3 * i], n = o->rows[3 * i + 1], kind = o->rows[3 * i + 2];
        double gap = 0.0;
        if (start + n > d->ne) return -1.0; /* not the rows expected: reported as unstable */
        if (kind == mjEQ_CONNECT || kind == mjEQ_WELD) {
            double x = pos[start], y = pos[start + 1], z = pos[start + 2];
            gap = sqrt(x * x + y * y + z * z);
        } else if (n > 0) {
            gap = fabs(pos[start]);
            for (int r = 1; r < n; r++)
                if (fabs(pos[start + r]) > gap) gap = fabs(pos[start + r]);
        }
        if (gap > worst) worst = gap;
    }
    return worst;
}

/* step(u, working=None, stuck=None): (applied (nu,), worst loop gap [m]) over one period; the
 * gap is -1 where the physics became unstable (a bad qacc warning or a non-finite qpos); None
 * if u is not nu finite numbers (nothing is stepped then). */
static PyObject *Stepper_step(Stepper *o, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 1 && nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "step(u) or step(u, working, stuck)");
        return NULL;
    }
    const int nu = o->nu;
    double *u = o->u;
    if (read_vector(args[0], u, nu, "u") < 0) {
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    for (int i = 0; i < nu; i++)
        if (!isfinite(u[i])) Py_RETURN_NONE;
    npy_intp dim = nu;
    PyObject *applied = PyArray_SimpleNew(1, &dim, NPY_DOUBLE);
    if (applied == NULL) return NULL;
    double *a = PyArray_DATA((PyArrayObject *)applied);
    for (int i = 0; i < nu; i++) { /* min(max(v, -lim), lim), as Plant.saturate */
        double v = u[i], lim = o->limit[i];
        v = -lim > v ? -lim : v;
        a[i] = lim < v ? lim : v;
    }
    if (nargs == 3) { /* drive faults: applied * working + stuck (u is free again: the scratch) */
        if (read_vector(args[1], u, nu, "working") < 0) {
            Py_DECREF(applied);
            return NULL;
        }
        for (int i = 0; i < nu; i++) a[i] *= u[i];
        if (read_vector(args[2], u, nu, "stuck") < 0) {
            Py_DECREF(applied);
            return NULL;
        }
        for (int i = 0; i < nu; i++) a[i] += u[i];
    }
    const mjModel *m = o->m;
    mjData *d = o->d;
    memcpy(d->ctrl, a, (size_t)nu * sizeof(double));
    double worst = 0.0;
    int lost = 0; /* MuJoCo made fewer equality rows than the loops' */
    for (int k = 0; k < o->n_sub; k++) {
        api.step(m, d);
        /* after mj_step the kinematics describe an earlier stage: recompute them at the new state */
        api.kinematics(m, d);
        double v = o->rows != NULL ? row_gap(o) : loop_gap(o);
        lost |= v < 0.0;
        if (v > worst) worst = v;
    }
    int stable = d->warning[mjWARN_BADQACC].number == 0 && !lost;
    for (int i = 0; stable && i < m->nq; i++) stable = isfinite(d->qpos[i]);
    return Py_BuildValue("(Nd)", applied, stable ? worst : -1.0);
}

static void Stepper_dealloc(Stepper *o) {
    Py_XDECREF(o->model_obj);
    Py_XDECREF(o->data_obj);
    free(o->site_a);
    free(o->site_b);
    free(o->rows);
    free(o->limit);
    free(o->u);
    Py_TYPE(o)->tp_free((PyObject *)o);
}

MJ_GUARDED(guarded_Stepper_step, Stepper_step)

static PyMethodDef Stepper_methods[] = {
    {"step", (PyCFunction)(void (*)(void))guarded_Stepper_step, METH_FASTCALL,
     "step(u, working=None, stuck=None): (applied, worst loop gap or -1 if unstable), or None for bad u."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject StepperType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "sliding_star.plant._plant_kernels.Stepper",
    .tp_basicsize = sizeof(Stepper),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "One control period of a plant's MjModel and MjData (see the module docstring).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Stepper_init,
    .tp_dealloc = (destructor)Stepper_dealloc,
    .tp_methods = Stepper_methods,
};

static PyMethodDef module_methods[] = {
    {"load", load_api, METH_O, "load(path): take MuJoCo's functions from its library at path."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef plant_kernels_module = {
    PyModuleDef_HEAD_INIT, "sliding_star.plant._plant_kernels",
    "One control period of the plant (mj_step and the loop closure) in one C call.", -1, module_methods,
};

PyMODINIT_FUNC PyInit__plant_kernels(void) {
    import_array();
    PyTypeObject *types[] = {&StepperType};
    const char *names[] = {"Stepper"};
    PyObject *mod = module_with_types(&plant_kernels_module, types, names, 1);
    if (mod == NULL) return NULL;
    if (PyModule_AddIntConstant(mod, "MUJOCO_VERSION", mjVERSION_HEADER) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
