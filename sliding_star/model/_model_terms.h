/* The robot model (2)-(6) in closed form: its constants, its terms at a platform position and the
 * inverse kinematics, in plain C on fixed structures.
 * Included by the model's sliding_star/model/_kernels.c (the Model type) and by the controllers'
 * controllers/c/_kernels.c (the GPC step evaluates the model in C). */
/* ================================================================================= Model */
/* Per leg: guide point p0 (x, z), guide direction e (x, z), arm length L, arm com (r_x, r_z),
 * m_arm, M_qq, M_phiphi, gravity on the drive coordinate g_q (RobotModel's attributes). */
typedef struct {
    double p0x, p0z, ex, ez, length, rx, rz, m_a, m_qq, m_pp, gq;
} LegConst;

typedef struct {
    PyObject_HEAD
    LegConst leg[3];
    double mp0, mp1, gp0, gp1, grav_x, grav_z; /* platform inertia, its weight, gravity */
} ModelObject;

/* The model terms at one platform position y (Model.evaluate). */
typedef struct {
    double q[3], jq[3][2], jphi[3][2], kv[3][2];
    double m11, m12, m22; /* R^T M R, eq. (3) */
    double g11, g12, g22; /* g(y) = (R^T M R)^-1, eq. (5) */
    double fg0, fg1;      /* F_g, eq. (4) */
} Terms;

/* Closed-form inverse kinematics of one leg: y - p0 = a e + b n (n = perp(e)), q = a + root,
 * root = sqrt(L^2 - b^2) (kinematics.leg_state); 0, or -1 if the arm cannot reach (x, z). */
static int leg_ik(const LegConst *c, double x, double z, double *a, double *b, double *root) {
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
static int evaluate_terms(const ModelObject *mo, double x, double z, Terms *t) {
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

/* f(y, y') of (5) at y' = (v0, v1): g(y) R^T (g0 - M R' y'). */
static void terms_f(const Terms *t, double v0, double v1, double out[2]) {
    double h0 = 0.0, h1 = 0.0;
    for (int i = 0; i < 3; i++) {
        double p = t->jphi[i][0] * v0 + t->jphi[i][1] * v1;
        p *= p;
        h0 += t->kv[i][0] * p;
        h1 += t->kv[i][1] * p;
    }
    out[0] = t->g11 * h0 + t->g12 * h1;
    out[1] = t->g12 * h0 + t->g22 * h1;
}

/* Minimum-norm drive forces for the resultant F = (f0, f1), eq. (6): J (J^T J)^-1 (F - F_g). */
static void terms_distribute(const Terms *t, double f0, double f1, double u[3]) {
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
static void terms_project_range(const Terms *t, double u[3]) {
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
static int inverse_kinematics(const ModelObject *mo, double x, double z, double q[3]) {
    for (int i = 0; i < 3; i++) {
        double a, b, root;
        if (leg_ik(&mo->leg[i], x, z, &a, &b, &root) != 0) return i + 1;
        q[i] = a + root;
    }
    return 0;
}

