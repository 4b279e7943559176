/* The generic GPC step (GenericGPC.control) and the methods that keep the kernel's state with a
 * step the Python ran (applied, history). Transcribes controllers.gpc_controller.GPC._fast_step.
 * Part of sliding_star.controllers._generic_kernels: included once by _generic_kernels.c. */
#ifndef SLIDING_STAR_GENERIC_CONTROL_H
#define SLIDING_STAR_GENERIC_CONTROL_H

/* (J^T J)^-1 rhs for J (nd, k) row-major and rhs (k, nrhs) column-major, in place (LAPACK's dgesv,
 * generic_step.solve_normal): 0, or -1 if J^T J is singular. */
static int solve_normal(int k, int nd, const double *jac, int nrhs, double *rhs) {
    double jtj[EST_MAX_N * EST_MAX_N];
    int piv[EST_MAX_N], n = k, info = 0;
    for (int a = 0; a < k; a++)
        for (int b = 0; b < k; b++) {
            double s = 0.0;
            for (int c = 0; c < nd; c++) s += jac[c * k + a] * jac[c * k + b];
            jtj[b * k + a] = s; /* symmetric: the same column-major */
        }
    api.dgesv(&n, &nrhs, jtj, &n, piv, rhs, &n, &info);
    return info == 0 ? 0 : -1;
}

/* u = J z (nd,) for z (k,). */
static void times_jacobian(int k, int nd, const double *jac, const double *z, double *u) {
    for (int c = 0; c < nd; c++) {
        double s = 0.0;
        for (int a = 0; a < k; a++) s += jac[c * k + a] * z[a];
        u[c] = s;
    }
}

/* The drive inputs u (nd,) from the designed moves v (nu,) at the point p with the drive Jacobian
 * jac (nd, k) (active rows): the incremental GPC's u(k) = u(k-1) + v (16) into act, then the
 * distribution (6) or the gravity compensation plus the designed drive inputs, the summed
 * increments re-projected on range(J) (GPC._fast_step). 0, or -1 (singular). */
static int generic_forces(const GenericGPCObject *self, const Point *p, const double *jac, const double *v,
                          const double *action, double *act, double *u) {
    const int k = self->k, nd = self->nd, nu = self->nu;
    double rhs[2 * EST_MAX_N], z[EST_MAX_INPUTS];
    for (int i = 0; i < nu; i++) act[i] = self->incremental ? action[i] + v[i] : v[i]; /* eq. (16) */
    if (!self->drives) { /* eq. (6) */
        for (int a = 0; a < k; a++) rhs[a] = act[a] - p->gravity[a];
        if (solve_normal(k, nd, jac, 1, rhs) < 0) return -1;
        times_jacobian(k, nd, jac, rhs, u);
        return 0;
    }
    if (!self->incremental) { /* eq. (6) with F = 0, plus the designed drive inputs */
        for (int a = 0; a < k; a++) rhs[a] = -p->gravity[a];
        if (solve_normal(k, nd, jac, 1, rhs) < 0) return -1;
        times_jacobian(k, nd, jac, rhs, u);
        for (int c = 0; c < nd; c++) u[c] = u[c] + act[c];
        return 0;
    }
    for (int a = 0; a < k; a++) { /* [J^T u(k) | -F_g]: the re-projection and the compensation in one solve */
        double s = 0.0;
        for (int c = 0; c < nd; c++) s += jac[c * k + a] * act[c];
        rhs[a] = s, rhs[k + a] = -p->gravity[a];
    }
    if (solve_normal(k, nd, jac, 2, rhs) < 0) return -1;
    times_jacobian(k, nd, jac, rhs, act);
    times_jacobian(k, nd, jac, rhs + k, z);
    for (int c = 0; c < nd; c++) u[c] = act[c] + z[c];
    return 0;
}

/* A velocity pass of the state estimate: h of (5) at the velocity v at the pool point `slot` (-1: none). */
typedef struct {
    int slot, moving;
    double v[EST_MAX_N], h[EST_MAX_N];
} VelocityPass;

/* The model at y(k) from one loop closure (started at the last step's configuration) and its
 * linearization: A2 (k, k) of (7)-(8) at y' = vk, the drive Jacobian jac (nd, k) (rows of lost
 * drives zeroed) and Bg (k, nu); the point's pool index, or -1 (the Python step decides). A probe
 * at the estimate's velocity on the estimate's point takes its velocity pass (the same numbers:
 * MuJoCo's velocity stage at the same configuration and velocity). */
static int generic_linearization(GenericGPCObject *self, const GenericInput *in, const double *vk,
                                 const VelocityPass *done, double *a2, double *jac, double *bg) {
    MjcfModel *o = self->model;
    const int k = self->k, nd = self->nd, nu = self->nu;
    double rows[(2 * EST_MAX_N + 1) * EST_MAX_N], f[(2 * EST_MAX_N + 1) * EST_MAX_N], den[EST_MAX_N];
    double g[EST_MAX_N * EST_MAX_N];
    int hi[EST_MAX_N], lo[EST_MAX_N];
    const int m = gs_probes(k, vk, self->eps, rows, hi, lo, den);
    const int slot = closed_point(o, in->y, self->has_last ? self->last_s : NULL);
    if (slot < 0 || small_inverse(o, o->pool[slot].reduced_mass, g) < 0) return -1;
    const Point *p = &o->pool[slot];
    memcpy(self->last_s, p->s, (size_t)o->nv * sizeof(double)); /* the next step's loop closure starts here */
    self->has_last = 1;
    int first = 0;
    if (done->slot == slot) {
        int same = 1;
        for (int i = 0; i < k; i++) same &= done->v[i] == rows[i];
        if (same) { /* row 0 (y' itself) at the estimate's velocity */
            if (done->moving)
                drift_of(o, g, done->h, f);
            else
                memset(f, 0, (size_t)k * sizeof(double));
            first = 1;
        }
    }
    for (int j = first; j < m; j++) point_drift(o, p, g, rows + (size_t)j * k, f + (size_t)j * k); /* eq. (5) */
    gs_velocity_matrix(k, f, hi, lo, den, a2);                                                /* eqs. (7)-(8) */
    for (int c = 0; c < nd; c++) /* J = (R^T T)^T, eq. (4) */
        for (int a = 0; a < k; a++) jac[c * k + a] = p->drive_map[a * nd + c] * (in->masked ? in->mask[c] : 1.0);
    for (int r = 0; r < k; r++) /* Bg = g (F designed) or g J^T (drive inputs designed), eq. (9) */
        for (int c = 0; c < nu; c++) {
            double s = 0.0;
            if (!self->drives)
                s = g[r * k + c];
            else
                for (int a = 0; a < k; a++) s += g[r * k + a] * jac[c * k + a];
            bg[r * nu + c] = s;
        }
    return slot;
}

/* The step after the state estimate: (u (nd,), designed (nu,)), or None (the Python step runs it). */
static PyObject *generic_step(GenericGPCObject *self, const GenericInput *in, const VelocityPass *done, double *u) {
    const int k = self->k, nd = self->nd, nu = self->nu, nx = self->nx;
    const double ts = self->ts;
    const Estimate *e = &self->est;
    double vk[EST_MAX_N], x[3 * EST_MAX_N], a2[EST_MAX_N * EST_MAX_N], jac[EST_MAX_INPUTS * EST_MAX_N];
    double bg[EST_MAX_N * EST_MAX_INPUTS], v[EST_MAX_INPUTS], act[EST_MAX_INPUTS];
    for (int i = 0; i < k; i++) { /* the backward differences of (15) */
        vk[i] = e->n_hist >= 1 ? (in->y[i] - e->hist[0][i]) / ts : 0.0;
        const double v1 = e->n_hist >= 2 ? (e->hist[0][i] - e->hist[1][i]) / ts : 0.0;
        x[i] = in->y[i], x[k + i] = vk[i]; /* X(k) = [y, y'] (10), or [y, y', (y' - y'(k-1)) / Ts] (15) */
        if (self->incremental) x[2 * k + i] = (vk[i] - v1) / ts;
    }
    const int slot = generic_linearization(self, in, vk, done, a2, jac, bg);
    if (slot < 0) Py_RETURN_NONE;
    double *a = self->amat, *b = self->bmat;
    if (gs_discrete_model(k, nu, self->incremental, ts, self->table, a2, bg, self->powers, a, b) < 0)
        Py_RETURN_NONE; /* (9) -> (10) or (14) */
    for (int r = 0; r < in->past_rows; r++) { /* X(k) predicted from a delayed reading (controllers.delay) */
        const double *vp = in->past + (size_t)r * nu;
        double xn[3 * EST_MAX_N];
        for (int i = 0; i < nx; i++) {
            double s = 0.0, t = 0.0;
            for (int j = 0; j < nx; j++) s += a[i * nx + j] * x[j];
            for (int c = 0; c < nu; c++) t += b[i * nu + c] * vp[c];
            xn[i] = s + t;
        }
        memcpy(x, xn, (size_t)nx * sizeof(double));
    }
    const ric_dims d = {nx, nu, k, self->n, self->n_o, self->n_u, self->tail};
    if (ric_solve(&d, a, b, self->cmat, x, self->wbuf, self->ric_qy, self->ric_qu, 1, v, self->ric_work, NULL) !=
        RIC_OK)
        Py_RETURN_NONE; /* (17)-(19) */
    if (generic_forces(self, &self->model->pool[slot], jac, v, in->action, act, u) < 0) Py_RETURN_NONE;
    double total = 0.0;
    for (int c = 0; c < nd; c++) total += u[c];
    if (!isfinite(total)) Py_RETURN_NONE;
    if (self->incremental) memcpy(in->action, act, (size_t)nu * sizeof(double));
    PyObject *uo = new_vector(u, nd);
    PyObject *dobj = uo != NULL ? new_vector(v, nu) : NULL;
    if (dobj == NULL) {
        Py_XDECREF(uo);
        return NULL;
    }
    return Py_BuildValue("(NN)", uo, dobj);
}

/* GenericGPC.control(y, w, action, age, past, mask): one step of controllers.gpc_controller.GPC on
 * a generic model from the reading y(k) (k,), `age` samples old: the state estimate (the model
 * acceleration under the forces applied over the period before the reading), then the fast
 * generic step on the past positions it gives. w (N, k); action: the incremental GPC's u(k-1)
 * (nu,), updated in place (else None); past: the inputs designed since a delayed reading (d, nu)
 * or None; mask: 1 for a drive in use, 0 for a lost one (nd,), or None.
 * Returns (u, designed); None if the step declines after the estimate (the Python step then runs
 * on history() and reports with applied()); False if the model cannot be evaluated at y. */
static PyObject *GenericGPC_control(GenericGPCObject *self, PyObject *const *args, Py_ssize_t nargs) {
    GenericInput in;
    if (parse_control(self, args, nargs, &in) < 0) return NULL;
    MjcfModel *o = self->model;
    Estimate *e = &self->est;
    const double *applied = est_applied_before(e, in.age);
    double accel[EST_MAX_N], u[EST_MAX_INPUTS];
    VelocityPass done = {.slot = -1};
    if (applied != NULL) { /* eqs. (4)-(5), the loops closed at y as the model's acceleration closes them */
        est_difference(e, in.y, done.v);
        const int slot = closed_point(o, in.y, NULL);
        if (slot < 0) Py_RETURN_FALSE;
        done.moving = velocity_force(o, &o->pool[slot], done.v, done.h);
        if (acceleration_of(o, &o->pool[slot], done.h, applied, accel) < 0) Py_RETURN_FALSE;
        done.slot = slot;
    }
    est_update(e, in.y, applied != NULL ? accel : NULL, self->incremental);
    PyObject *out = generic_step(self, &in, &done, u);
    if (out != NULL && out != Py_None) est_record(e, u);
    return out;
}

/* GenericGPC.applied(u, s): the drive inputs (nd,) of a step the Python ran (after control()
 * declined) and the joint coordinates (nv,) of its model evaluation (the next loop closure's start). */
static PyObject *GenericGPC_applied(GenericGPCObject *self, PyObject *const *args, Py_ssize_t nargs) {
    double u[EST_MAX_INPUTS];
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "applied(u, s) takes 2 arguments");
        return NULL;
    }
    if (read_vector(args[0], u, self->nd, "u") < 0 || read_vector(args[1], self->last_s, self->model->nv, "s") < 0)
        return NULL;
    self->has_last = 1;
    est_record(&self->est, u);
    Py_RETURN_NONE;
}

/* GenericGPC.history(): the past positions (each (k,)) of the last reading's backward differences. */
static PyObject *GenericGPC_history(GenericGPCObject *self, PyObject *unused) {
    (void)unused;
    PyObject *out = PyList_New(self->est.n_hist);
    for (Py_ssize_t i = 0; out != NULL && i < self->est.n_hist; i++) {
        PyObject *p = new_vector(self->est.hist[i], self->k);
        if (p == NULL) {
            Py_CLEAR(out);
            break;
        }
        PyList_SET_ITEM(out, i, p);
    }
    return out;
}

#endif
