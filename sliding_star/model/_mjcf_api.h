/* The library functions the compiled generic model calls, found at run time: MuJoCo's from the
 * library the mujoco package has loaded already (dlopen of its path, dlsym of each name), LAPACK's
 * from SciPy (the capsules of scipy.linalg.cython_lapack: the routines the Python reference calls
 * through scipy.linalg.lapack). The extension links against neither; it is compiled against the
 * headers of the mujoco wheel, and `load_api` refuses a library of another version (the layout of
 * mjModel and mjData changes between versions). Part of sliding_star.model._mjcf_kernels (and of
 * sliding_star.plant._plant_kernels, which steps the physics: mj_step). */
#ifndef SLIDING_STAR_MJCF_API_H
#define SLIDING_STAR_MJCF_API_H

#include <dlfcn.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>
#include <mujoco/mujoco.h>

typedef void (*mj_stage_fn)(const mjModel *, mjData *);
typedef void (*lapack_dgesv_fn)(int *n, int *nrhs, double *a, int *lda, int *ipiv, double *b, int *ldb,
                                int *info);
typedef void (*lapack_dgetrf_fn)(int *m, int *n, double *a, int *lda, int *ipiv, int *info);
typedef void (*lapack_dgetri_fn)(int *n, double *a, int *lda, int *ipiv, double *work, int *lwork, int *info);
typedef void (*lapack_dgetrs_fn)(char *trans, int *n, int *nrhs, double *a, int *lda, int *ipiv, double *b,
                                 int *ldb, int *info);

/* The functions called, one table for the process (filled once by load_api). */
typedef struct {
    int (*version)(void);
    int (*is_sparse)(const mjModel *);
    mj_stage_fn kinematics, com_pos, make_constraint, fwd_position, make_m, fwd_velocity, com_vel, rne_post, step;
    void (*full_m)(const mjModel *, const mjData *, mjtNum *);
    void (*rne)(const mjModel *, mjData *, int, mjtNum *);
    lapack_dgesv_fn dgesv;
    lapack_dgetrf_fn dgetrf;
    lapack_dgetri_fn dgetri;
    lapack_dgetrs_fn dgetrs;
    void (**user_error)(const char *); /* MuJoCo's mju_user_error: where its fatal errors go */
    PyObject *fatal_error;             /* mujoco.FatalError, what the bindings raise for them */
    int ready;
} Api;

static Api api;

/* One LAPACK routine of scipy.linalg.cython_lapack's capsules, or NULL with ImportError set. */
static void *scipy_routine(PyObject *capi, const char *name) {
    PyObject *cap = PyDict_GetItemString(capi, name); /* borrowed */
    if (cap == NULL) {
        PyErr_Format(PyExc_ImportError, "scipy.linalg.cython_lapack has no %s", name);
        return NULL;
    }
    return PyCapsule_GetPointer(cap, PyCapsule_GetName(cap));
}

static int load_lapack(void) {
    PyObject *mod = PyImport_ImportModule("scipy.linalg.cython_lapack");
    if (mod == NULL) return -1;
    PyObject *capi = PyObject_GetAttrString(mod, "__pyx_capi__");
    Py_DECREF(mod);
    if (capi == NULL) return -1;
    api.dgesv = (lapack_dgesv_fn)scipy_routine(capi, "dgesv");
    api.dgetrf = (lapack_dgetrf_fn)scipy_routine(capi, "dgetrf");
    api.dgetri = (lapack_dgetri_fn)scipy_routine(capi, "dgetri");
    api.dgetrs = (lapack_dgetrs_fn)scipy_routine(capi, "dgetrs");
    Py_DECREF(capi);
    return (api.dgesv && api.dgetrf && api.dgetri && api.dgetrs) ? 0 : -1;
}

/* MuJoCo's functions from the library at `path` (already loaded by the mujoco package: the same
 * copy), or -1 with ImportError set. */
static int load_mujoco(const char *path) {
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
    if (lib == NULL) lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        PyErr_Format(PyExc_ImportError, "cannot open MuJoCo's library %s: %s", path, dlerror());
        return -1;
    }
    const char *names[] = {"mj_version", "mj_isSparse", "mj_kinematics", "mj_comPos", "mj_makeConstraint",
                           "mj_fwdPosition", "mj_makeM", "mj_fwdVelocity", "mj_comVel", "mj_rnePostConstraint",
                           "mj_fullM", "mj_rne", "mj_step", "mju_user_error"};
    void *found[14];
    for (int i = 0; i < 14; i++) {
        found[i] = dlsym(lib, names[i]);
        if (found[i] == NULL) {
            PyErr_Format(PyExc_ImportError, "MuJoCo's library %s has no %s", path, names[i]);
            return -1;
        }
    }
    api.version = (int (*)(void))found[0];
    api.is_sparse = (int (*)(const mjModel *))found[1];
    mj_stage_fn *stages[] = {&api.kinematics, &api.com_pos, &api.make_constraint, &api.fwd_position,
                             &api.make_m, &api.fwd_velocity, &api.com_vel, &api.rne_post};
    for (int i = 0; i < 8; i++) *stages[i] = (mj_stage_fn)found[2 + i];
    api.full_m = (void (*)(const mjModel *, const mjData *, mjtNum *))found[10];
    api.rne = (void (*)(const mjModel *, mjData *, int, mjtNum *))found[11];
    api.step = (mj_stage_fn)found[12];
    api.user_error = (void (**)(const char *))found[13];
    if (api.version() != mjVERSION_HEADER) {
        PyErr_Format(PyExc_ImportError, "MuJoCo's library is version %d, the extension was built for %d",
                     api.version(), mjVERSION_HEADER);
        return -1;
    }
    return 0;
}

/* mujoco.FatalError, or -1 with ImportError set. */
static int load_fatal_error(void) {
    PyObject *mod = PyImport_ImportModule("mujoco");
    if (mod == NULL) return -1;
    Py_XDECREF(api.fatal_error);
    api.fatal_error = PyObject_GetAttrString(mod, "FatalError");
    Py_DECREF(mod);
    return api.fatal_error == NULL ? -1 : 0;
}

/* MuJoCo's fatal errors (mju_error: an arena too small for the model, ...) inside a kernel call.
 * Called outside the bindings, MuJoCo's default handler would print the message, write
 * MUJOCO_LOG.TXT and exit the process; `guarded` installs a handler that jumps back to the call
 * instead, which then raises mujoco.FatalError with MuJoCo's message, as the bindings' own calls
 * do. The MjData of such a call is left as MuJoCo stopped it (not to be stepped on). */
static jmp_buf mj_error_jump;
static char mj_error_text[512];

static void mj_error_trap(const char *msg) {
    snprintf(mj_error_text, sizeof mj_error_text, "%s", msg);
    longjmp(mj_error_jump, 1);
}

typedef PyObject *(*fastcall_fn)(PyObject *, PyObject *const *, Py_ssize_t);

/* fn(self, args, nargs) with MuJoCo's fatal errors raised as mujoco.FatalError (re-entrant: an
 * outer guarded call's jump is restored on return). */
static PyObject *guarded(fastcall_fn fn, PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    void (*saved)(const char *) = *api.user_error;
    jmp_buf outer;
    memcpy(outer, mj_error_jump, sizeof(jmp_buf));
    *api.user_error = mj_error_trap;
    if (setjmp(mj_error_jump) != 0) {
        *api.user_error = saved;
        memcpy(mj_error_jump, outer, sizeof(jmp_buf));
        PyErr_SetString(api.fatal_error, mj_error_text);
        return NULL;
    }
    PyObject *result = fn(self, args, nargs);
    *api.user_error = saved;
    memcpy(mj_error_jump, outer, sizeof(jmp_buf));
    return result;
}

/* NAME(self, args, nargs): IMPL through `guarded`, for a method table. */
#define MJ_GUARDED(name, impl)                                                                          \
    static PyObject *name(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {                   \
        return guarded((fastcall_fn)(void (*)(void))(impl), self, args, nargs);                         \
    }

/* load(path): fill the function table from MuJoCo's library at `path` and SciPy's LAPACK. */
static PyObject *load_api(PyObject *module, PyObject *arg) {
    (void)module;
    const char *path = PyUnicode_AsUTF8(arg);
    if (path == NULL) return NULL;
    api.ready = 0;
    if (load_mujoco(path) < 0 || load_lapack() < 0 || load_fatal_error() < 0) return NULL;
    api.ready = 1;
    Py_RETURN_NONE;
}

#endif
