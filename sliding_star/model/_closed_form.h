/* Sliding Star's model (2)-(6) in closed form, in plain C on fixed structures: its constants, its
 * terms at a platform position, the dynamics and inverse dynamics (4)-(5), the distribution (6), the
 * inverse kinematics of the legs and the forward kinematics of the platform sensor. C99 and libm
 * only, no Python API, no allocation. Units: positions [m], velocities [m/s], forces [N], masses [kg].
 *
 * Shared by the model's compiled kernel (sliding_star/model/_model_terms.h wraps these in the Model
 * type), the controllers' compiled GPC and PSD (controllers/c/, which evaluate the model in C) and
 * the exported C of sliding-star export-c, which copies this file (ssc_closed_form.h). Every
 * function is static inline, so that a translation unit that uses a few of them (the exported PSD,
 * the exported GPC) compiles without warnings about the others. */
#ifndef SLIDING_STAR_CLOSED_FORM_H
#define SLIDING_STAR_CLOSED_FORM_H

#include <math.h>

/* Per leg: guide point p0 (x, z), guide direction e (x, z), arm length L, arm com (r_x, r_z),
 * m_arm, M_qq, M_phiphi of eq. (1), gravity on the drive coordinate g_q and the drive's viscous
 * friction b [N s/m] (its joint damping) (RobotModel's attributes). */
typedef struct {
    double p0x, p0z, ex, ez, length, rx, rz, m_a, m_qq, m_pp, gq, b;
} LegConst;

/* The model's constants: the legs, the platform's inertia (with its armature), its weight
 * m_platform g and gravity g (RobotModel.platform_inertia, geometry.m_platform, geometry.gravity). */
typedef struct {
    LegConst leg[3];
    double mp0, mp1, gp0, gp1, grav_x, grav_z; /* platform inertia, its weight, gravity */
} ModelConst;

/* The model terms at one platform position y (Model.evaluate). */
typedef struct {
    double q[3];          /* drive positions (inverse kinematics) [m] */
    double jq[3][2];      /* rows of R for the drives, J = dq/dy [-], eq. (2) */
    double jphi[3][2];    /* rows of R for the arms, dphi/dy [rad/m], eq. (2) */
    double kv[3][2];      /* R^T (g0 - M R' y') = sum_i kv_i (jphi_i . y')^2 [kg m], eq. (3) */
    double b[3];          /* the drives' viscous friction [N s/m]: h gets -sum_i b_i jq_i (jq_i . y') */
    double m11, m12, m22; /* R^T M R, eq. (3) */
    double g11, g12, g22; /* g(y) = (R^T M R)^-1, eq. (5) */
    double fg0, fg1;      /* F_g, eq. (4) */
} Terms;

/* Closed-form inverse kinematics of one leg: y - p0 = a e + b n (n = perp(e)), q = a + root,
 * root = sqrt(L^2 - b^2) (kinematics.leg_state); 0, or -1 if the arm cannot reach (x, z). */
static inline int leg_ik(const LegConst *c, double x, double z, double *a, double *b, double *root) {
    const double relx = x - c->p0x, relz = z - c->p0z;
    *a = relx * c->ex + relz * c->ez;
    *b = -relx * c->ez + relz * c->ex;
    const double disc = c->length * c->length - *b * *b;
    if (!(disc > 0.0)) return -1;
    *root = sqrt(disc);
    return 0;
}

/* The model terms at y = (x, z) in one pass over the legs: 0, or 1 + the index of the leg that
 * cannot reach (x, z). */
static inline int model_terms(const ModelConst *mo, double x, double z, Terms *t) {
    double m11 = 0.0, m12 = 0.0, m22 = 0.0, fg0 = 0.0, fg1 = 0.0;
    const double grav_x = mo->grav_x, grav_z = mo->grav_z;
    for (int i = 0; i < 3; i++) {
        const LegConst *c = &mo->leg[i];
        const double ex = c->ex, ez = c->ez, length = c->length, m_a = c->m_a, m_qq = c->m_qq, m_pp = c->m_pp;
        double a, b, root;
        if (leg_ik(c, x, z, &a, &b, &root) != 0) return i + 1;
        t->q[i] = a + root;
        const double ux = (-root * ex - b * ez) / length;
        const double uz = (-root * ez + b * ex) / length;
        const double upx = -uz, upz = ux; /* u_perp */
        const double ue = ux * ex + uz * ez;
        const double upe = upx * ex + upz * ez;
        /* Rows of R, eq. (2): dq/dy = u / (u.e), dphi/dy = (u_perp - (u_perp.e) dq/dy) / L. */
        const double jqx = ux / ue, jqz = uz / ue;
        const double jpx = (upx - upe * jqx) / length, jpz = (upz - upe * jqz) / length;
        /* Arm com offset r and w = dr/dphi; M_q,phi = m_a e.w, eq. (1). */
        const double rpx = c->rx * ux + c->rz * upx, rpz = c->rx * uz + c->rz * upz;
        const double wx = c->rx * upx - c->rz * ux, wz = c->rx * upz - c->rz * uz;
        const double m_qp = m_a * (ex * wx + ez * wz);
        /* R^T M R, eq. (3). */
        m11 += m_qq * jqx * jqx + 2.0 * m_qp * jqx * jpx + m_pp * jpx * jpx;
        m12 += m_qq * jqx * jqz + m_qp * (jqx * jpz + jpx * jqz) + m_pp * jpx * jpz;
        m22 += m_qq * jqz * jqz + 2.0 * m_qp * jqz * jpz + m_pp * jpz * jpz;
        /* R^T (g0 - M R' y') per leg is phi'^2 times a fixed vector kv, eq. (3). */
        const double qdd = length / ue;
        const double pdd = -upe / ue;
        const double cq = m_a * (ex * rpx + ez * rpz) - (m_qq * qdd + m_qp * pdd);
        const double cp = -(m_qp * qdd + m_pp * pdd);
        t->kv[i][0] = jqx * cq + jpx * cp;
        t->kv[i][1] = jqz * cq + jpz * cp;
        /* F_g = R^T g_r, eq. (4). */
        const double ga = m_a * (wx * grav_x + wz * grav_z);
        fg0 += jqx * c->gq + jpx * ga;
        fg1 += jqz * c->gq + jpz * ga;
        t->jq[i][0] = jqx;
        t->jq[i][1] = jqz;
        t->jphi[i][0] = jpx;
        t->jphi[i][1] = jpz;
        t->b[i] = c->b;
    }
    m11 += mo->mp0;
    m22 += mo->mp1;
    const double det = m11 * m22 - m12 * m12;
    t->m11 = m11;
    t->m12 = m12;
    t->m22 = m22;
    t->g11 = m22 / det;
    t->g12 = -m12 / det;
    t->g22 = m11 / det;
    t->fg0 = fg0 + mo->gp0;
    t->fg1 = fg1 + mo->gp1;
    return 0;
}

/* h = R^T (g0 - M R' y') - J^T B J y' at y' = (v0, v1), eq. (3) with the drives' viscous friction
 * [N] (PointTerms.velocity_term). */
static inline void terms_velocity_term(const Terms *t, double v0, double v1, double h[2]) {
    double h0 = 0.0, h1 = 0.0;
    for (int i = 0; i < 3; i++) {
        double p = t->jphi[i][0] * v0 + t->jphi[i][1] * v1;
        p *= p;
        h0 += t->kv[i][0] * p;
        h1 += t->kv[i][1] * p;
    }
    for (int i = 0; i < 3; i++) {
        if (t->b[i] == 0.0) continue;
        const double qd = t->b[i] * (t->jq[i][0] * v0 + t->jq[i][1] * v1); /* the friction force b q' */
        h0 -= t->jq[i][0] * qd;
        h1 -= t->jq[i][1] * qd;
    }
    h[0] = h0;
    h[1] = h1;
}

/* f(y, y') of (5) at y' = (v0, v1): g(y) R^T (g0 - M R' y') [m/s^2]. */
static inline void terms_f(const Terms *t, double v0, double v1, double out[2]) {
    double h[2];
    terms_velocity_term(t, v0, v1, h);
    out[0] = t->g11 * h[0] + t->g12 * h[1];
    out[1] = t->g12 * h[0] + t->g22 * h[1];
}

/* y'' [m/s^2] at y' = (v0, v1) under drive forces u (3) [N], eqs. (4)-(5): g(y) (h + J^T u + F_g). */
static inline void terms_acceleration(const Terms *t, double v0, double v1, const double u[3], double out[2]) {
    double h[2], f0 = t->fg0, f1 = t->fg1;
    terms_velocity_term(t, v0, v1, h);
    for (int i = 0; i < 3; i++) { /* J^T u + F_g, eq. (4) */
        f0 += t->jq[i][0] * u[i];
        f1 += t->jq[i][1] * u[i];
    }
    out[0] = t->g11 * (h[0] + f0) + t->g12 * (h[1] + f1); /* eq. (5) */
    out[1] = t->g12 * (h[0] + f0) + t->g22 * (h[1] + f1);
}

/* The resultant F [N] giving y'' = (a0, a1) at y' = (v0, v1), from (5): R^T M R y'' - h. */
static inline void terms_inverse_dynamics(const Terms *t, double v0, double v1, double a0, double a1,
                                          double out[2]) {
    double h[2];
    terms_velocity_term(t, v0, v1, h);
    out[0] = t->m11 * a0 + t->m12 * a1 - h[0];
    out[1] = t->m12 * a0 + t->m22 * a1 - h[1];
}

/* Minimum-norm drive forces for the resultant F = (f0, f1), eq. (6): J (J^T J)^-1 (F - F_g). */
static inline void terms_distribute(const Terms *t, double f0, double f1, double u[3]) {
    const double a0 = t->jq[0][0], a1 = t->jq[0][1], b0 = t->jq[1][0], b1 = t->jq[1][1];
    const double c0 = t->jq[2][0], c1 = t->jq[2][1];
    const double s11 = a0 * a0 + b0 * b0 + c0 * c0;
    const double s12 = a0 * a1 + b0 * b1 + c0 * c1;
    const double s22 = a1 * a1 + b1 * b1 + c1 * c1;
    const double d0 = f0 - t->fg0, d1 = f1 - t->fg1;
    const double det = s11 * s22 - s12 * s12;
    const double l0 = (s22 * d0 - s12 * d1) / det;
    const double l1 = (s11 * d1 - s12 * d0) / det;
    u[0] = a0 * l0 + a1 * l1;
    u[1] = b0 * l0 + b1 * l1;
    u[2] = c0 * l0 + c1 * l1;
}

/* J (J^T J)^-1 J^T u: the part of drive forces u that moves the platform (in place). */
static inline void terms_project_range(const Terms *t, double u[3]) {
    const double a0 = t->jq[0][0], a1 = t->jq[0][1], b0 = t->jq[1][0], b1 = t->jq[1][1];
    const double c0 = t->jq[2][0], c1 = t->jq[2][1];
    const double s11 = a0 * a0 + b0 * b0 + c0 * c0;
    const double s12 = a0 * a1 + b0 * b1 + c0 * c1;
    const double s22 = a1 * a1 + b1 * b1 + c1 * c1;
    const double d0 = a0 * u[0] + b0 * u[1] + c0 * u[2];
    const double d1 = a1 * u[0] + b1 * u[1] + c1 * u[2];
    const double det = s11 * s22 - s12 * s12;
    const double l0 = (s22 * d0 - s12 * d1) / det;
    const double l1 = (s11 * d1 - s12 * d0) / det;
    u[0] = a0 * l0 + a1 * l1;
    u[1] = b0 * l0 + b1 * l1;
    u[2] = c0 * l0 + c1 * l1;
}

/* Drive positions q = a + sqrt(L^2 - b^2) (inverse kinematics): 0, or 1 + the leg out of reach. */
static inline int model_inverse_kinematics(const ModelConst *mo, double x, double z, double q[3]) {
    for (int i = 0; i < 3; i++) {
        double a, b, root;
        if (leg_ik(&mo->leg[i], x, z, &a, &b, &root) != 0) return i + 1;
        q[i] = a + root;
    }
    return 0;
}

/* The platform sensor (kinematics.forward_kinematics): the platform position y (2) [m] from the
 * drive positions q (3) [m], legs (3, 5) row-major (p0x, p0z, ex, ez, L per leg): the radical
 * centre of the three circles the arms' ends reach, then Gauss-Newton until a step shorter than
 * tol [m] or max_iter steps. 0, or -1 (q not finite, or no finite result). */
static inline int forward_kinematics(const double legs[15], double tol, int max_iter, const double q[3],
                                     double y[2]) {
    if (!(isfinite(q[0]) && isfinite(q[1]) && isfinite(q[2]))) return -1;
    double c[3][4]; /* centre x, z, L, |c|^2 - L^2 */
    for (int i = 0; i < 3; i++) {
        const double *l = legs + 5 * i;
        const double cx = l[0] + q[i] * l[2], cz = l[1] + q[i] * l[3];
        c[i][0] = cx, c[i][1] = cz, c[i][2] = l[4], c[i][3] = cx * cx + cz * cz - l[4] * l[4];
    }
    /* Radical centre: 2 (c_i - c_0) . y = |c_i|^2 - L_i^2 - (|c_0|^2 - L_0^2), i = 1, 2. */
    const double a11 = 2.0 * (c[1][0] - c[0][0]), a12 = 2.0 * (c[1][1] - c[0][1]);
    const double a21 = 2.0 * (c[2][0] - c[0][0]), a22 = 2.0 * (c[2][1] - c[0][1]);
    const double b1 = c[1][3] - c[0][3], b2 = c[2][3] - c[0][3];
    double det = a11 * a22 - a12 * a21;
    y[0] = (a22 * b1 - a12 * b2) / det;
    y[1] = (a11 * b2 - a21 * b1) / det;
    /* Gauss-Newton on |y - c_i| - L_i with the 2x2 normal equations in closed form. */
    for (int it = 0; it < max_iter; it++) {
        double n11 = 0.0, n12 = 0.0, n22 = 0.0, g0 = 0.0, g1 = 0.0;
        for (int i = 0; i < 3; i++) {
            const double dx = y[0] - c[i][0], dz = y[1] - c[i][1];
            const double dist = sqrt(dx * dx + dz * dz);
            const double r = dist - c[i][2];
            const double jx = dx / dist, jz = dz / dist;
            n11 += jx * jx;
            n12 += jx * jz;
            n22 += jz * jz;
            g0 += jx * r;
            g1 += jz * r;
        }
        det = n11 * n22 - n12 * n12;
        const double sx = -(n22 * g0 - n12 * g1) / det, sz = -(n11 * g1 - n12 * g0) / det;
        y[0] += sx;
        y[1] += sz;
        if (sqrt(sx * sx + sz * sz) < tol) break;
    }
    return isfinite(y[0]) && isfinite(y[1]) ? 0 : -1;
}

#endif /* SLIDING_STAR_CLOSED_FORM_H */
