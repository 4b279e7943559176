/* The compiled generic model's terms: the velocity-free terms at a closed configuration (R (2),
 * R^T M R (3), F_g and R^T T (4)), the velocity terms h = R^T (g0 - M R' y') of (5) from MuJoCo's
 * bias forces and bias accelerations, and the warm-started choice of the configuration a platform
 * position is closed from, transcribing sliding_star.model.mjcf_model.GenericModel (_point,
 * _point_here, _velocity_pass). Part of sliding_star.model._mjcf_kernels: included once by
 * _mjcf_kernels.c after _mjcf_closure.h. */
#ifndef SLIDING_STAR_MJCF_TERMS_H
#define SLIDING_STAR_MJCF_TERMS_H

/* The inverse of Phi_s's other columns (column-major, into p->inverse) by LAPACK's dgetrf and
 * dgetri (LoopClosure.inverse_other): 0, or -1 if singular. */
static int other_inverse(MjcfModel *o, double *inverse) {
    int n = o->no, info = 0, lwork = o->nv * 64;
    jacobian_columns(o, o->d, o->other, n, inverse);
    api.dgetrf(&n, &n, inverse, &n, o->piv, &info);
    if (info == 0) api.dgetri(&n, inverse, &n, o->piv, o->work, &lwork, &info);
    return info == 0 ? 0 : -1;
}

/* The world positions of the connected points less their bodies' root subtree com (P, 3). */
static void point_levers(const MjcfModel *o, double *lever) {
    const mjData *d = o->d;
    for (int p = 0; p < o->np; p++) {
        const double *com = d->subtree_com + 3 * o->root[p];
        double pos[3];
        if (o->site[p] >= 0) {
            memcpy(pos, d->site_xpos + 3 * o->site[p], sizeof(pos));
        } else { /* a body anchor: xpos + xmat anchor */
            const double *x = d->xpos + 3 * o->body[p], *r = d->xmat + 9 * o->body[p], *a = o->anchor + 3 * p;
            for (int i = 0; i < 3; i++) pos[i] = x[i] + (r[3 * i] * a[0] + r[3 * i + 1] * a[1] + r[3 * i + 2] * a[2]);
        }
        for (int i = 0; i < 3; i++) lever[3 * p + i] = pos[i] - com[i];
    }
}

/* The velocity-free terms at the closed configuration where MuJoCo's data stands, into point p
 * (GenericModel._point_here): 0, or -1 at a singular configuration.
 * Long: R (2), the mass matrix and forces at rest, and the four reduced products in one pass. */
static int point_terms(MjcfModel *o, Point *p) {
    const mjModel *m = o->m;
    mjData *d = o->d;
    const int nv = o->nv, k = o->k, no = o->no, nm = o->nm, nu = o->nu;
    if (other_inverse(o, p->inverse) < 0) return -1;
    jacobian_columns(o, d, o->platform, k, o->phi_y);
    for (int i = 0; i < no; i++) /* x = Phi_o^-1 Phi_y: s_o' = -x y', eq. (2) */
        for (int c = 0; c < k; c++) {
            double acc = 0.0;
            for (int j = 0; j < no; j++) acc += p->inverse[j * no + i] * o->phi_y[c * nm + j];
            o->x[i * k + c] = acc;
        }
    double gain = max_abs(o->x, no * k);
    if (!(gain <= o->singular_gain)) return -1;
    memset(p->r, 0, (size_t)nv * k * sizeof(double));
    for (int c = 0; c < k; c++) p->r[o->platform[c] * k + c] = 1.0;
    for (int i = 0; i < no; i++)
        for (int c = 0; c < k; c++) p->r[o->other[i] * k + c] = -o->x[i * k + c];
    if (o->light) api.make_m(m, d);
    api.full_m(m, d, o->full_m);
    memset(d->qvel, 0, (size_t)nv * sizeof(double));
    api.fwd_velocity(m, d); /* at rest: gravity (and springs, if any) */
    for (int i = 0; i < nv; i++) {
        o->g_r[i] = d->qfrc_passive[i] - d->qfrc_bias[i];
        p->rest[i] = o->general ? o->g_r[i] : d->qfrc_bias[i];
    }
    point_levers(o, p->lever);
    for (int i = 0; i < nv; i++) /* M R */
        for (int c = 0; c < k; c++) {
            double acc = 0.0;
            for (int j = 0; j < nv; j++) acc += o->full_m[i * nv + j] * p->r[j * k + c];
            o->mr[i * k + c] = acc;
        }
    for (int j = 0; j < nm; j++) /* Phi_s' s' -> -R^T M R' y' (R' y' = -Phi_o^-1 Phi_s' s' on the other rows) */
        for (int c = 0; c < k; c++) {
            double acc = 0.0;
            for (int i = 0; i < no; i++) acc += p->inverse[j * no + i] * o->mr[o->other[i] * k + c];
            p->rdot_map[j * k + c] = acc;
        }
    for (int a = 0; a < k; a++) {
        for (int c = 0; c < k; c++) {
            double acc = 0.0;
            for (int i = 0; i < nv; i++) acc += p->r[i * k + a] * o->mr[i * k + c];
            p->reduced_mass[a * k + c] = acc; /* eq. (3) */
        }
        double acc = 0.0;
        for (int i = 0; i < nv; i++) acc += p->r[i * k + a] * o->g_r[i];
        p->gravity[a] = acc; /* F_g, eq. (4) */
        for (int c = 0; c < nu; c++) p->drive_map[a * nu + c] = p->r[o->drive[c] * k + a] * o->gear[c]; /* R^T T */
    }
    return 0;
}

/* Phi_s' s' (m,) into o->phi_dot from the connected points' accelerations at s'' = 0 (MuJoCo's
 * data at p->s, its velocity stage at s'): a = a_o + alpha x r + w x (v_o + w x r) from MuJoCo's
 * com-based bias accelerations (cacc at qacc = 0) and velocities (cvel) of their bodies, first
 * point of each loop minus the second (GenericModel._velocity_pass, PointTransport). */
static void point_phi_dot(MjcfModel *o, const Point *p) {
    const mjModel *m = o->m;
    mjData *d = o->d;
    api.rne_post(m, d);
    for (int q = 0; q < o->np; q++) {
        const double *a6 = d->cacc + 6 * o->body[q], *v6 = d->cvel + 6 * o->body[q], *r = p->lever + 3 * q;
        const double *w = v6;
        double v[3], *a = o->acc + 3 * q;
        v[0] = v6[3] + (w[1] * r[2] - w[2] * r[1]); /* v_o + w x r */
        v[1] = v6[4] + (w[2] * r[0] - w[0] * r[2]);
        v[2] = v6[5] + (w[0] * r[1] - w[1] * r[0]);
        a[0] = a6[3] + (a6[1] * r[2] - a6[2] * r[1]) + (w[1] * v[2] - w[2] * v[1]);
        a[1] = a6[4] + (a6[2] * r[0] - a6[0] * r[2]) + (w[2] * v[0] - w[0] * v[2]);
        a[2] = a6[5] + (a6[0] * r[1] - a6[1] * r[0]) + (w[0] * v[1] - w[1] * v[0]);
    }
    for (int i = 0; i < o->nm; i++) { /* first point of the loop minus the second, on the kept rows */
        int row = o->rows[i], loop = row / 3, axis = row % 3;
        o->phi_dot[i] = o->acc[3 * (2 * loop) + axis] - o->acc[3 * (2 * loop + 1) + axis];
    }
}

/* Phi_s (m, nv) of the kept rows at s + c sd, row-major, into out (MuJoCo's data moved there):
 * 0, or -1 if MuJoCo made another number of equality rows. */
static int shifted_jacobian(MjcfModel *o, const double *s, const double *sd, double c, double *out) {
    const int nv = o->nv;
    double *x = o->shifted;
    for (int i = 0; i < nv; i++) x[i] = s[i] + c * sd[i];
    if (position(o, o->d, x) < 0) return -1;
    for (int i = 0; i < o->nm; i++) memcpy(out + (size_t)i * nv, o->d->efc_J + (size_t)o->rows[i] * nv,
                                           (size_t)nv * sizeof(double));
    return 0;
}

/* Phi_s' s' (m,) into o->phi_dot as the derivative of Phi_s along s' by a fourth-order central
 * difference (GenericModel.phi_dot_sd_difference: loops closed by welds or joint equalities),
 * MuJoCo's data back at p->s after it: 0, or -1 if MuJoCo made another number of rows. */
static int difference_phi_dot(MjcfModel *o, const Point *p, const double *sd) {
    const int nv = o->nv, nm = o->nm, size = nm * nv;
    double scale = max_abs(sd, nv);
    if (scale == 0.0) {
        memset(o->phi_dot, 0, (size_t)nm * sizeof(double));
        return 0;
    }
    double h = o->jacobian_step / scale, *one = o->dphi_one, *two = o->dphi_two, *x = o->shifted;
    if (shifted_jacobian(o, p->s, sd, -1.0 * h, one) < 0) return -1;
    for (int i = 0; i < nv; i++) x[i] = p->s[i] + (1.0 * h) * sd[i];
    if (position(o, o->d, x) < 0) return -1;
    for (int i = 0; i < nm; i++)
        for (int j = 0; j < nv; j++) one[i * nv + j] = o->d->efc_J[o->rows[i] * nv + j] - one[i * nv + j];
    if (shifted_jacobian(o, p->s, sd, -2.0 * h, two) < 0) return -1;
    for (int i = 0; i < nv; i++) x[i] = p->s[i] + (2.0 * h) * sd[i];
    if (position(o, o->d, x) < 0) return -1;
    for (int i = 0; i < nm; i++)
        for (int j = 0; j < nv; j++) two[i * nv + j] = o->d->efc_J[o->rows[i] * nv + j] - two[i * nv + j];
    for (int e = 0; e < size; e++) one[e] = (8.0 * one[e] - two[e]) / (12.0 * h); /* dPhi_s/dt along s' */
    for (int i = 0; i < nm; i++) {
        double acc = 0.0;
        for (int j = 0; j < nv; j++) acc += one[i * nv + j] * sd[j];
        o->phi_dot[i] = acc;
    }
    if (position(o, o->d, p->s) < 0) return -1;
    o->here = (int)(p - o->pool);
    return 0;
}

/* h = R^T (g0 - M R' y') (k,) of (5) at point p (MuJoCo's data at p->s) for the joint velocity
 * sd (nv,), and Phi_s' s' (m,) into o->phi_dot (GenericModel._velocity_pass): g0 from MuJoCo's
 * bias forces at s' less those at rest; Phi_s' s' from the connected points' accelerations
 * (point_phi_dot) or, where a weld or a joint equality closes a loop, by differences
 * (difference_phi_dot). 0, or -1 (h NaN) if MuJoCo made another number of rows. */
static int velocity_terms(MjcfModel *o, const Point *p, const double *sd, double *h) {
    const mjModel *m = o->m;
    mjData *d = o->d;
    const int nv = o->nv, k = o->k;
    memcpy(d->qvel, sd, (size_t)nv * sizeof(double));
    memset(d->qacc, 0, (size_t)nv * sizeof(double));
    double *hv = o->forces;
    if (o->general) {
        api.fwd_velocity(m, d);
        for (int i = 0; i < nv; i++) hv[i] = (d->qfrc_passive[i] - d->qfrc_bias[i]) - p->rest[i];
    } else { /* the bias forces alone (as MuJoCo's velocity stage computes them) */
        api.com_vel(m, d);
        api.rne(m, d, 0, hv);
        for (int i = 0; i < nv; i++) hv[i] = p->rest[i] - hv[i];
    }
    for (int c = 0; c < k; c++) {
        double acc = 0.0;
        for (int i = 0; i < nv; i++) acc += hv[i] * p->r[i * k + c];
        h[c] = acc;
    }
    if (o->np > 0) {
        point_phi_dot(o, p);
    } else if (difference_phi_dot(o, p, sd) < 0) {
        for (int c = 0; c < k; c++) h[c] = NAN; /* the methods decline a non-finite result */
        return -1;
    }
    for (int c = 0; c < k; c++) {
        double acc = 0.0;
        for (int i = 0; i < o->nm; i++) acc += o->phi_dot[i] * p->rdot_map[i * k + c];
        h[c] += acc; /* - R^T M R' y', eq. (5) */
    }
    return 0;
}

/* The inverse (k, k) of a small row-major matrix by dgetrf and dgetri (terms.small_inverse): 0 or -1. */
static int small_inverse(MjcfModel *o, const double *a, double *inv) {
    int n = o->k, info = 0, lwork = 64 * o->nv;
    double lu[64];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) lu[j * n + i] = a[i * n + j];
    api.dgetrf(&n, &n, lu, &n, o->piv, &info);
    if (info == 0) api.dgetri(&n, lu, &n, o->piv, o->work, &lwork, &info);
    if (info != 0) return -1;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            inv[i * n + j] = lu[j * n + i];
            if (!isfinite(inv[i * n + j])) return -1;
        }
    return 0;
}

/* s' = R y' (nv,) into o->sd; whether any entry is non-zero. */
static int joint_velocity(MjcfModel *o, const Point *p, const double *yd) {
    int moving = 0;
    for (int i = 0; i < o->nv; i++) {
        double acc = 0.0;
        for (int c = 0; c < o->k; c++) acc += p->r[i * o->k + c] * yd[c];
        o->sd[i] = acc;
        moving |= acc != 0.0;
    }
    return moving;
}

/* h = R^T (g0 - M R' y') (k,) of (5) at point p (MuJoCo's data at p->s) for the platform velocity
 * yd (k,): zeros at rest (f(y, 0) = 0 exactly, section 2.1). Whether yd moves the joints. */
static int velocity_force(MjcfModel *o, const Point *p, const double *yd, double *h) {
    if (joint_velocity(o, p, yd)) {
        velocity_terms(o, p, o->sd, h);
        return 1;
    }
    memset(h, 0, (size_t)o->k * sizeof(double));
    return 0;
}

/* f = g h (k,) of (5) from g = (R^T M R)^-1 (k, k) and h of velocity_force. */
static void drift_of(const MjcfModel *o, const double *g, const double *h, double *f) {
    const int k = o->k;
    for (int i = 0; i < k; i++) {
        double acc = 0.0;
        for (int c = 0; c < k; c++) acc += h[c] * g[i * k + c];
        f[i] = acc; /* f = g h, eq. (5) */
    }
}

/* f (k,) of (5) at point p for the platform velocity yd (k,) (velocity_force, drift_of). */
static void point_drift(MjcfModel *o, const Point *p, const double *g, const double *yd, double *f) {
    double h[MAX_OUTPUTS];
    if (velocity_force(o, p, yd, h))
        drift_of(o, g, h, f);
    else
        memset(f, 0, (size_t)o->k * sizeof(double));
}

/* y'' = (R^T M R)^-1 (h + F_g + R^T T u) (k,) of (4)-(5) at point p from h of velocity_force under
 * the drive inputs u (nu,) into out: 0, or -1 if R^T M R is singular. */
static int acceleration_of(MjcfModel *o, const Point *p, const double *h, const double *u, double *out) {
    const int k = o->k, nu = o->nu;
    double lu[MAX_OUTPUTS * MAX_OUTPUTS];
    for (int a = 0; a < k; a++) {
        double acc = 0.0;
        for (int c = 0; c < nu; c++) acc += p->drive_map[a * nu + c] * u[c];
        out[a] = h[a] + (p->gravity[a] + acc); /* h + F, F = F_g + R^T T u, eq. (4) */
        for (int c = 0; c < k; c++) lu[c * k + a] = p->reduced_mass[a * k + c];
    }
    int n = k, one = 1, info = 0;
    api.dgesv(&n, &one, lu, &n, o->piv, out, &n, &info);
    return info == 0 ? 0 : -1;
}

/* y'' (k,) of (4)-(5) at point p for the platform velocity yd (k,) under the drive inputs u (nu,)
 * (velocity_force, acceleration_of): 0, or -1 if R^T M R is singular. */
static inline int point_acceleration(MjcfModel *o, const Point *p, const double *yd, const double *u, double *out) {
    double h[MAX_OUTPUTS];
    velocity_force(o, p, yd, h);
    return acceleration_of(o, p, h, u, out);
}

/* Put pool point `slot` at the front of the recent ones, in the place of `replaces` (or -1). */
static void remember(MjcfModel *o, int slot, int replaces) {
    int kept[64], n = 0;
    kept[n++] = slot;
    for (int i = 0; i < o->n_recent && n < o->keep; i++)
        if (o->recent[i] != replaces) kept[n++] = o->recent[i];
    memcpy(o->recent, kept, (size_t)n * sizeof(int));
    o->n_recent = n;
}

/* The nearest in y of the recent points within the warm radius of y (and of the guess), or -1;
 * its distance in *distance (LoopClosure.near). */
static int nearest(const MjcfModel *o, const double *y, const double *guess, double *distance) {
    double best = o->warm_radius;
    int near = -1;
    for (int i = 0; i < o->n_recent; i++) {
        const Point *p = &o->pool[o->recent[i]];
        double e = max_distance(y, p->y, o->k);
        if (e <= best && (guess == NULL || max_distance(guess, p->s, o->nv) <= o->warm_radius)) {
            best = e;
            near = o->recent[i];
        }
    }
    *distance = best;
    return near;
}

/* The velocity-free terms at the platform position y (k,), loops closed from the nearest recent
 * point or else from the guess (or home) (GenericModel._point): the pool index of the point
 * (MuJoCo's data left at it), or -1 where the reference raises. */
static int closed_point(MjcfModel *o, const double *y, const double *guess) {
    const int nv = o->nv, k = o->k;
    double distance;
    int near = nearest(o, y, guess, &distance);
    if (near >= 0 && distance == 0.0) {
        if (o->here != near) {
            if (position(o, o->d, o->pool[near].s) < 0) return -1;
            o->here = near;
        }
        return near;
    }
    int slot = 0; /* a pool point that is not a recent one */
    for (int used = 1; used;) {
        used = 0;
        for (int i = 0; i < o->n_recent; i++) used |= o->recent[i] == slot;
        if (used) slot++;
    }
    Point *p = &o->pool[slot];
    int closed = 0, continues = 0;
    if (near >= 0) {
        const Point *n = &o->pool[near];
        for (int i = 0; i < nv; i++) {
            double acc = 0.0;
            for (int c = 0; c < k; c++) acc += n->r[i * k + c] * (y[c] - n->y[c]);
            p->s[i] = n->s[i] + acc; /* first-order prediction along R = ds/dy */
        }
        for (int c = 0; c < k; c++) p->s[o->platform[c]] = y[c];
        closed = continues = warm_newton(o, p->s) == 0;
    }
    if (!closed) {
        memcpy(p->s, guess != NULL ? guess : o->home, (size_t)nv * sizeof(double));
        for (int c = 0; c < k; c++) p->s[o->platform[c]] = y[c];
        if (close_loops(o, p->s) < 0) return -1;
        continues = guess == NULL;
    }
    memcpy(p->y, y, (size_t)k * sizeof(double));
    if (point_terms(o, p) < 0) return -1;
    o->here = slot;
    if (continues) remember(o, slot, near);
    return slot;
}

#endif
