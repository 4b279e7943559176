/* Sliding Star's nominal model in closed form (ssc_model.h). */
#include <math.h>

#include "ssc_model.h"
#include "ssc_params.h"

/* Closed-form inverse kinematics of one leg: y - p0 = a e + b n (n = perp(e)), q = a + root,
 * root = sqrt(L^2 - b^2); 0, or -1 if the arm cannot reach (x, z). */
static int leg_ik(const ssc_leg *c, double x, double z, double *a, double *b, double *root) {
    const double relx = x - c->p0x, relz = z - c->p0z;
    double disc;
    *a = relx * c->ex + relz * c->ez;
    *b = -relx * c->ez + relz * c->ex;
    disc = c->length * c->length - *b * *b;
    if (!(disc > 0.0)) return -1;
    *root = sqrt(disc);
    return 0;
}

int ssc_model_terms(double x, double z, ssc_terms *t) {
    double m11 = 0.0, m12 = 0.0, m22 = 0.0, fg0 = 0.0, fg1 = 0.0, det;
    const double grav_x = ssc_gravity[0], grav_z = ssc_gravity[1];
    int i;
    for (i = 0; i < 3; i++) {
        const ssc_leg *c = &ssc_legs[i];
        const double ex = c->ex, ez = c->ez, length = c->length, m_a = c->m_a, m_qq = c->m_qq, m_pp = c->m_pp;
        double a, b, root;
        if (leg_ik(c, x, z, &a, &b, &root) != 0) return i + 1;
        t->q[i] = a + root;
        {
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
            /* R^T (g0 - M R' y') per leg is phi'^2 times a fixed vector kv, eq. (3). */
            const double qdd = length / ue;
            const double pdd = -upe / ue;
            const double cq = m_a * (ex * rpx + ez * rpz) - (m_qq * qdd + m_qp * pdd);
            const double cp = -(m_qp * qdd + m_pp * pdd);
            /* F_g = R^T g_r, eq. (4). */
            const double ga = m_a * (wx * grav_x + wz * grav_z);
            /* R^T M R, eq. (3). */
            m11 += m_qq * jqx * jqx + 2.0 * m_qp * jqx * jpx + m_pp * jpx * jpx;
            m12 += m_qq * jqx * jqz + m_qp * (jqx * jpz + jpx * jqz) + m_pp * jpx * jpz;
            m22 += m_qq * jqz * jqz + 2.0 * m_qp * jqz * jpz + m_pp * jpz * jpz;
            t->kv[i][0] = jqx * cq + jpx * cp;
            t->kv[i][1] = jqz * cq + jpz * cp;
            fg0 += jqx * c->gq + jpx * ga;
            fg1 += jqz * c->gq + jpz * ga;
            t->jq[i][0] = jqx;
            t->jq[i][1] = jqz;
            t->jphi[i][0] = jpx;
            t->jphi[i][1] = jpz;
        }
    }
    m11 += ssc_platform_inertia[0];
    m22 += ssc_platform_inertia[1];
    det = m11 * m22 - m12 * m12;
    t->m11 = m11;
    t->m12 = m12;
    t->m22 = m22;
    t->g11 = m22 / det;
    t->g12 = -m12 / det;
    t->g22 = m11 / det;
    t->fg0 = fg0 + ssc_platform_weight[0];
    t->fg1 = fg1 + ssc_platform_weight[1];
    return 0;
}

/* h = R^T (g0 - M R' y') at y' = (v0, v1), eq. (3). */
static void velocity_term(const ssc_terms *t, double v0, double v1, double *h0, double *h1) {
    int i;
    *h0 = 0.0;
    *h1 = 0.0;
    for (i = 0; i < 3; i++) {
        double p = t->jphi[i][0] * v0 + t->jphi[i][1] * v1;
        p *= p;
        *h0 += t->kv[i][0] * p;
        *h1 += t->kv[i][1] * p;
    }
}

void ssc_model_f(const ssc_terms *t, double v0, double v1, double out[2]) {
    double h0, h1;
    velocity_term(t, v0, v1, &h0, &h1);
    out[0] = t->g11 * h0 + t->g12 * h1;
    out[1] = t->g12 * h0 + t->g22 * h1;
}

void ssc_model_distribute(const ssc_terms *t, double f0, double f1, double u[3]) {
    const double a0 = t->jq[0][0], a1 = t->jq[0][1], b0 = t->jq[1][0], b1 = t->jq[1][1];
    const double c0 = t->jq[2][0], c1 = t->jq[2][1];
    const double s11 = a0 * a0 + b0 * b0 + c0 * c0;
    const double s12 = a0 * a1 + b0 * b1 + c0 * c1;
    const double s22 = a1 * a1 + b1 * b1 + c1 * c1;
    const double d0 = f0 - t->fg0, d1 = f1 - t->fg1;
    const double det = s11 * s22 - s12 * s12;
    const double l0 = (s22 * d0 - s12 * d1) / det; /* (J^T J)^-1 (F - F_g) */
    const double l1 = (s11 * d1 - s12 * d0) / det;
    u[0] = a0 * l0 + a1 * l1;
    u[1] = b0 * l0 + b1 * l1;
    u[2] = c0 * l0 + c1 * l1;
}

void ssc_model_project_range(const ssc_terms *t, double u[3]) {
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

void ssc_model_acceleration(const ssc_terms *t, double v0, double v1, const double u[3], double out[2]) {
    double h0, h1, f0 = t->fg0, f1 = t->fg1;
    int i;
    velocity_term(t, v0, v1, &h0, &h1);
    for (i = 0; i < 3; i++) { /* J^T u + F_g, eq. (4) */
        f0 += t->jq[i][0] * u[i];
        f1 += t->jq[i][1] * u[i];
    }
    out[0] = t->g11 * (h0 + f0) + t->g12 * (h1 + f1); /* eq. (5) */
    out[1] = t->g12 * (h0 + f0) + t->g22 * (h1 + f1);
}

void ssc_model_inverse_dynamics(const ssc_terms *t, double v0, double v1, double a0, double a1, double out[2]) {
    double h0, h1;
    velocity_term(t, v0, v1, &h0, &h1);
    out[0] = t->m11 * a0 + t->m12 * a1 - h0;
    out[1] = t->m12 * a0 + t->m22 * a1 - h1;
}

int ssc_inverse_kinematics(double x, double z, double q[3]) {
    int i;
    for (i = 0; i < 3; i++) {
        double a, b, root;
        if (leg_ik(&ssc_legs[i], x, z, &a, &b, &root) != 0) return i + 1;
        q[i] = a + root;
    }
    return 0;
}

int ssc_forward_kinematics(const double q[3], double y[2]) {
    double c[3][4]; /* centre x, z, L, |c|^2 - L^2 */
    double a11, a12, a21, a22, b1, b2, det;
    int i, it;
    if (!(isfinite(q[0]) && isfinite(q[1]) && isfinite(q[2]))) return -1;
    for (i = 0; i < 3; i++) {
        const ssc_leg *l = &ssc_sensor_legs[i];
        const double cx = l->p0x + q[i] * l->ex, cz = l->p0z + q[i] * l->ez;
        c[i][0] = cx, c[i][1] = cz, c[i][2] = l->length, c[i][3] = cx * cx + cz * cz - l->length * l->length;
    }
    /* Radical centre: 2 (c_i - c_0) . y = |c_i|^2 - L_i^2 - (|c_0|^2 - L_0^2), i = 1, 2. */
    a11 = 2.0 * (c[1][0] - c[0][0]), a12 = 2.0 * (c[1][1] - c[0][1]);
    a21 = 2.0 * (c[2][0] - c[0][0]), a22 = 2.0 * (c[2][1] - c[0][1]);
    b1 = c[1][3] - c[0][3], b2 = c[2][3] - c[0][3];
    det = a11 * a22 - a12 * a21;
    y[0] = (a22 * b1 - a12 * b2) / det;
    y[1] = (a11 * b2 - a21 * b1) / det;
    /* Gauss-Newton on |y - c_i| - L_i with the 2x2 normal equations in closed form. */
    for (it = 0; it < SSC_FK_MAX_ITER; it++) {
        double n11 = 0.0, n12 = 0.0, n22 = 0.0, g0 = 0.0, g1 = 0.0, sx, sz;
        for (i = 0; i < 3; i++) {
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
        sx = -(n22 * g0 - n12 * g1) / det, sz = -(n11 * g1 - n12 * g0) / det;
        y[0] += sx;
        y[1] += sz;
        if (sqrt(sx * sx + sz * sz) < SSC_FK_TOL) break;
    }
    return isfinite(y[0]) && isfinite(y[1]) ? 0 : -1;
}
