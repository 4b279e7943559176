/* The nominal model of an MJCF robot in independent coordinates (ssc_gmodel.h). */
#include <math.h>
#include <string.h>

#include "ssc_gmodel.h"

#define CLOSURE_TOLERANCE 1e-13 /* loop residual at which Newton's method stops [m] */
#define STEP_TOLERANCE 1e-13    /* Gauss-Newton step at which the forward kinematics stops */
#define MAX_NEWTON 50

/* ------------------------------------------------------------------ small linear algebra */
static int lu_factor(int n, double *a, int *piv) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        double best = fabs(a[k * n + k]);
        for (i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > best) best = fabs(a[i * n + k]), p = i;
        piv[k] = p;
        if (!(best > 0.0)) return -1;
        if (p != k)
            for (j = 0; j < n; j++) {
                const double t = a[k * n + j];
                a[k * n + j] = a[p * n + j], a[p * n + j] = t;
            }
        for (i = k + 1; i < n; i++) {
            const double l = a[i * n + k] / a[k * n + k];
            a[i * n + k] = l;
            for (j = k + 1; j < n; j++) a[i * n + j] -= l * a[k * n + j];
        }
    }
    return 0;
}

/* b (n) := A^-1 b from the LU of lu_factor. */
static void lu_solve(int n, const double *lu, const int *piv, double *b) {
    int i, j;
    for (i = 0; i < n; i++) {
        const double t = b[piv[i]];
        b[piv[i]] = b[i], b[i] = t;
        for (j = 0; j < i; j++) b[i] -= lu[i * n + j] * b[j];
    }
    for (i = n - 1; i >= 0; i--) {
        for (j = i + 1; j < n; j++) b[i] -= lu[i * n + j] * b[j];
        b[i] /= lu[i * n + i];
    }
}

int ssc_solve_small(int n, double *a, double *b, int nrhs) {
    int piv[SSC_NV > 8 ? SSC_NV : 8], c, i;
    double col[SSC_NV > 8 ? SSC_NV : 8];
    if (n > (SSC_NV > 8 ? SSC_NV : 8) || lu_factor(n, a, piv) != 0) return -1;
    for (c = 0; c < nrhs; c++) {
        for (i = 0; i < n; i++) col[i] = b[i * nrhs + c];
        lu_solve(n, a, piv, col);
        for (i = 0; i < n; i++) b[i * nrhs + c] = col[i];
    }
    return 0;
}

static void cross(const double a[3], const double b[3], double out[3]) {
    const double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    out[0] = x, out[1] = y, out[2] = z;
}

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* ------------------------------------------------------------------------ kinematics */
static void quat_mul(const double a[4], const double b[4], double out[4]) {
    const double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    const double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    const double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    const double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    out[0] = w, out[1] = x, out[2] = y, out[3] = z;
}

static void quat_to_mat(const double q[4], double m[9]) {
    const double q00 = q[0] * q[0], q01 = q[0] * q[1], q02 = q[0] * q[2], q03 = q[0] * q[3];
    const double q11 = q[1] * q[1], q12 = q[1] * q[2], q13 = q[1] * q[3];
    const double q22 = q[2] * q[2], q23 = q[2] * q[3], q33 = q[3] * q[3];
    if (q[0] == 1.0 && q[1] == 0.0 && q[2] == 0.0 && q[3] == 0.0) {
        m[0] = m[4] = m[8] = 1.0, m[1] = m[2] = m[3] = m[5] = m[6] = m[7] = 0.0;
        return;
    }
    m[0] = q00 + q11 - q22 - q33, m[4] = q00 - q11 + q22 - q33, m[8] = q00 - q11 - q22 + q33;
    m[1] = 2 * (q12 - q03), m[2] = 2 * (q13 + q02), m[3] = 2 * (q12 + q03);
    m[5] = 2 * (q23 - q01), m[6] = 2 * (q13 - q02), m[7] = 2 * (q23 + q01);
}

static void mat_vec(const double m[9], const double v[3], double out[3]) {
    const double x = m[0] * v[0] + m[1] * v[1] + m[2] * v[2], y = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    const double z = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
    out[0] = x, out[1] = y, out[2] = z;
}

/* v rotated by the quaternion q (MuJoCo's formula: t = q_w v + q_xyz x v, v + 2 q_xyz x t). */
static void rot_vec_quat(const double v[3], const double q[4], double out[3]) {
    double t[3];
    if (q[0] == 1.0 && q[1] == 0.0 && q[2] == 0.0 && q[3] == 0.0) {
        out[0] = v[0], out[1] = v[1], out[2] = v[2];
        return;
    }
    t[0] = q[0] * v[0] + q[2] * v[2] - q[3] * v[1];
    t[1] = q[0] * v[1] + q[3] * v[0] - q[1] * v[2];
    t[2] = q[0] * v[2] + q[1] * v[1] - q[2] * v[0];
    out[0] = v[0] + 2 * (q[2] * t[2] - q[3] * t[1]);
    out[1] = v[1] + 2 * (q[3] * t[0] - q[1] * t[2]);
    out[2] = v[2] + 2 * (q[1] * t[1] - q[2] * t[0]);
}

/* Body frames, joint axes and anchors, coms, world inertias and sites at s, as MuJoCo's kinematics
 * computes them (a slide moves by s - qpos0 along its axis, a hinge turns by s - qpos0 about its
 * axis through its anchor; the orientation renormalised where it drifted beyond 1e-15).
 *
 * Long: one pass over the tree, each body's frame, joints, com and inertia in MuJoCo's order. */
static void kinematics(const double *s, ssc_gpoint *p) {
    double quat[SSC_NB][4];
    int b, j, i, k;
    memset(p->xpos[0], 0, sizeof(p->xpos[0]));
    quat[0][0] = 1.0, quat[0][1] = quat[0][2] = quat[0][3] = 0.0;
    quat_to_mat(quat[0], p->xmat[0]);
    for (b = 1; b < SSC_NB; b++) {
        const int par = ssc_body_parent[b];
        double xq[4], xp[3], norm;
        mat_vec(p->xmat[par], &ssc_body_pos[3 * b], xp);
        for (i = 0; i < 3; i++) xp[i] += p->xpos[par][i];
        quat_mul(quat[par], &ssc_body_quat[4 * b], xq);
        for (k = 0; k < ssc_body_jntnum[b]; k++) {
            const int jid = ssc_body_jntadr[b] + k;
            const double angle = s[jid] - ssc_qpos0[jid];
            rot_vec_quat(&ssc_jnt_axis[3 * jid], xq, p->xaxis[jid]);
            rot_vec_quat(&ssc_jnt_pos[3 * jid], xq, p->xanchor[jid]);
            for (i = 0; i < 3; i++) p->xanchor[jid][i] += xp[i];
            if (ssc_jnt_hinge[jid] == 0) {
                for (i = 0; i < 3; i++) xp[i] += p->xaxis[jid][i] * angle;
            } else {
                double ql[4] = {1.0, 0.0, 0.0, 0.0}, v[3];
                if (angle != 0.0) {
                    const double sn = sin(angle * 0.5);
                    ql[0] = cos(angle * 0.5);
                    for (i = 0; i < 3; i++) ql[1 + i] = ssc_jnt_axis[3 * jid + i] * sn;
                }
                quat_mul(xq, ql, xq);
                rot_vec_quat(&ssc_jnt_pos[3 * jid], xq, v);
                for (i = 0; i < 3; i++) xp[i] = p->xanchor[jid][i] - v[i];
            }
        }
        norm = sqrt(xq[0] * xq[0] + xq[1] * xq[1] + xq[2] * xq[2] + xq[3] * xq[3]);
        if (fabs(norm - 1.0) > 1e-15) {
            const double inv = 1.0 / norm;
            for (i = 0; i < 4; i++) xq[i] *= inv;
        }
        memcpy(quat[b], xq, sizeof(xq));
        memcpy(p->xpos[b], xp, sizeof(xp));
        quat_to_mat(quat[b], p->xmat[b]);
        { /* com and inertia in the world frame: R_i diag(I) R_i^T, R_i = xmat iquat */
            double qi[4], ri[9];
            mat_vec(p->xmat[b], &ssc_body_ipos[3 * b], p->com[b]);
            for (i = 0; i < 3; i++) p->com[b][i] += xp[i];
            quat_mul(quat[b], &ssc_body_iquat[4 * b], qi);
            quat_to_mat(qi, ri);
            for (i = 0; i < 3; i++)
                for (j = 0; j < 3; j++) {
                    double acc = 0.0;
                    for (k = 0; k < 3; k++) acc += ri[3 * i + k] * ssc_body_inertia[3 * b + k] * ri[3 * j + k];
                    p->inertia[b][3 * i + j] = acc;
                }
        }
    }
    for (i = 0; i < SSC_NSITE; i++) {
        const int sb = ssc_site_body[i];
        mat_vec(p->xmat[sb], &ssc_site_pos[3 * i], p->site[i]);
        for (k = 0; k < 3; k++) p->site[i][k] += p->xpos[sb][k];
    }
}

/* Column j of the Jacobian of a point P moving with a body whose chain holds dof j. */
static void column(const ssc_gpoint *p, int j, const double P[3], double out[3]) {
    if (ssc_jnt_hinge[j]) {
        const double d[3] = {P[0] - p->xanchor[j][0], P[1] - p->xanchor[j][1], P[2] - p->xanchor[j][2]};
        cross(p->xaxis[j], d, out);
    } else {
        memcpy(out, p->xaxis[j], 3 * sizeof(double));
    }
}

/* The kept loop residuals (site 1 - site 2 of each connect, the rows MuJoCo's planar model keeps). */
static void residual(const ssc_gpoint *p, double res[SSC_NC]) {
    int r;
    for (r = 0; r < SSC_NC; r++) {
        const int e = ssc_row_eq[r], ax = ssc_row_axis[r];
        res[r] = p->site[2 * e][ax] - p->site[2 * e + 1][ax];
    }
}

/* Phi_s (SSC_NC x SSC_NV) of the kept residuals. */
static void constraint_jacobian(const ssc_gpoint *p, double phi[SSC_NC][SSC_NV]) {
    int r, side, c;
    memset(phi, 0, sizeof(double) * SSC_NC * SSC_NV);
    for (r = 0; r < SSC_NC; r++) {
        const int e = ssc_row_eq[r], ax = ssc_row_axis[r];
        for (side = 0; side < 2; side++) {
            const int site = 2 * e + side, b = ssc_site_body[site];
            for (c = 0; c < ssc_chain_len[b]; c++) {
                const int j = ssc_chain[b * SSC_NV + c];
                double col[3];
                column(p, j, p->site[site], col);
                phi[r][j] += side == 0 ? col[ax] : -col[ax];
            }
        }
    }
}

/* ------------------------------------------------------------------------ the terms */
/* Newton's method on the loop residuals over the non-platform coordinates, the platform's held at
 * y; leaves p's kinematics and the LU of Phi_o at the result. 0, or -1. */
static int close_loops(const double y[SSC_NY], ssc_gpoint *p) {
    double phi[SSC_NC][SSC_NV];
    double res[SSC_NC];
    int it, i, j;
    for (i = 0; i < SSC_NY; i++) p->s[ssc_platform[i]] = y[i];
    for (it = 0; it < MAX_NEWTON; it++) {
        double worst = 0.0;
        kinematics(p->s, p);
        residual(p, res);
        for (i = 0; i < SSC_NC; i++) worst = fmax(worst, fabs(res[i]));
        if (!isfinite(worst)) return -1;
        constraint_jacobian(p, phi);
        for (i = 0; i < SSC_NOTHER; i++)
            for (j = 0; j < SSC_NOTHER; j++) p->lu[i][j] = phi[i][ssc_other[j]];
        if (lu_factor(SSC_NOTHER, &p->lu[0][0], p->piv) != 0) return -1;
        if (worst <= CLOSURE_TOLERANCE) return 0;
        lu_solve(SSC_NOTHER, &p->lu[0][0], p->piv, res);
        for (i = 0; i < SSC_NOTHER; i++) p->s[ssc_other[i]] -= res[i];
    }
    return -1;
}

/* M (nv x nv): sum over bodies of m Jv^T Jv + Jw^T I Jw at the com, plus the armature. */
static void mass_matrix(const ssc_gpoint *p, double m[SSC_NV][SSC_NV]) {
    int b, a, c, i;
    memset(m, 0, sizeof(double) * SSC_NV * SSC_NV);
    for (b = 1; b < SSC_NB; b++) {
        double cols[SSC_NV][3];
        const int n = ssc_chain_len[b];
        for (a = 0; a < n; a++) column(p, ssc_chain[b * SSC_NV + a], p->com[b], cols[a]);
        for (a = 0; a < n; a++)
            for (c = 0; c < n; c++) {
                const int ja = ssc_chain[b * SSC_NV + a], jc = ssc_chain[b * SSC_NV + c];
                double v = ssc_body_mass[b] * dot3(cols[a], cols[c]);
                if (ssc_jnt_hinge[ja] && ssc_jnt_hinge[jc]) {
                    double iw[3];
                    mat_vec(p->inertia[b], p->xaxis[jc], iw);
                    v += dot3(p->xaxis[ja], iw);
                }
                m[ja][jc] += v;
            }
    }
    for (i = 0; i < SSC_NV; i++) m[i][i] += ssc_armature[i];
}

/* The velocity-free terms at the closed configuration p->s (p's kinematics and LU of Phi_o set). */
static int point_terms(ssc_gpoint *p) {
    double phi[SSC_NC][SSC_NV], m[SSC_NV][SSC_NV];
    double g_r[SSC_NV], a[SSC_NY * SSC_NY];
    int i, j, c, b;
    constraint_jacobian(p, phi);
    /* R: identity platform rows, s_o' = -Phi_o^-1 Phi_y y', eq. (2). */
    memset(p->r, 0, sizeof(p->r));
    for (c = 0; c < SSC_NY; c++) {
        double col[SSC_NOTHER];
        for (i = 0; i < SSC_NOTHER; i++) col[i] = phi[i][ssc_platform[c]];
        lu_solve(SSC_NOTHER, &p->lu[0][0], p->piv, col);
        for (i = 0; i < SSC_NOTHER; i++) p->r[ssc_other[i]][c] = -col[i];
        p->r[ssc_platform[c]][c] = 1.0;
    }
    mass_matrix(p, m);
    for (i = 0; i < SSC_NV; i++) g_r[i] = 0.0;
    for (b = 1; b < SSC_NB; b++) /* gravity at the coms: g_r = sum Jv^T m (1 - gravcomp) g, eq. (4) */
        for (c = 0; c < ssc_chain_len[b]; c++) {
            const int j2 = ssc_chain[b * SSC_NV + c];
            double col[3], w[3] = {ssc_gravity[0], ssc_gravity[1], ssc_gravity[2]};
            column(p, j2, p->com[b], col);
            for (i = 0; i < 3; i++) w[i] *= ssc_body_weight[b]; /* the mass less its gravcomp share */
            g_r[j2] += dot3(col, w);
        }
    for (i = 0; i < SSC_NV; i++)
        for (c = 0; c < SSC_NY; c++) {
            double acc = 0.0;
            for (j = 0; j < SSC_NV; j++) acc += m[i][j] * p->r[j][c];
            p->mr[i][c] = acc;
        }
    for (i = 0; i < SSC_NY; i++) {
        double acc = 0.0;
        for (j = 0; j < SSC_NV; j++) acc += p->r[j][i] * g_r[j];
        p->fg[i] = acc; /* F_g = R^T g_r */
        for (c = 0; c < SSC_NY; c++) {
            acc = 0.0;
            for (j = 0; j < SSC_NV; j++) acc += p->r[j][i] * p->mr[j][c];
            p->rmr[i][c] = acc; /* R^T M R, eq. (3) */
        }
    }
    for (i = 0; i < SSC_NU; i++) /* J = drive rows of R times the gear, eq. (4) */
        for (c = 0; c < SSC_NY; c++) p->jac[i][c] = p->r[ssc_drive[i]][c] * ssc_gear[i];
    memcpy(a, p->rmr, sizeof(a));
    for (i = 0; i < SSC_NY; i++)
        for (c = 0; c < SSC_NY; c++) p->g[i][c] = i == c ? 1.0 : 0.0;
    if (ssc_solve_small(SSC_NY, a, &p->g[0][0], SSC_NY) != 0) return -1; /* g = (R^T M R)^-1, eq. (5) */
    return 0;
}

int ssc_gmodel_point(const double y[SSC_NY], const double guess[SSC_NV], ssc_gpoint *p) {
    memcpy(p->s, guess, sizeof(p->s));
    if (close_loops(y, p) != 0) return -1;
    return point_terms(p);
}

/* Newton's method from a predicted start near a solved configuration: 0 (closed, p's kinematics and
 * LU there), or -1 if the residual does not halve at every update (at most 8). */
static int warm_newton(ssc_gpoint *p) {
    double phi[SSC_NC][SSC_NV], res[SSC_NC], last = INFINITY;
    int it, i, j;
    for (it = 0; it < 8; it++) {
        double worst = 0.0;
        kinematics(p->s, p);
        residual(p, res);
        for (i = 0; i < SSC_NC; i++) worst = fmax(worst, fabs(res[i]));
        if (!(worst < 0.5 * last)) return -1;
        constraint_jacobian(p, phi);
        for (i = 0; i < SSC_NOTHER; i++)
            for (j = 0; j < SSC_NOTHER; j++) p->lu[i][j] = phi[i][ssc_other[j]];
        if (lu_factor(SSC_NOTHER, &p->lu[0][0], p->piv) != 0) return -1;
        if (worst <= CLOSURE_TOLERANCE) return 0;
        lu_solve(SSC_NOTHER, &p->lu[0][0], p->piv, res);
        for (i = 0; i < SSC_NOTHER; i++) p->s[ssc_other[i]] -= res[i];
        last = worst;
    }
    return -1;
}

/* The nearest recent configuration within the radius of y (and of the guess), or -1; its distance. */
static int nearest(const ssc_warm *w, const double y[SSC_NY], const double *guess, double *distance) {
    double best = SSC_WARM_RADIUS;
    int e, i, found = -1;
    for (e = 0; e < w->n; e++) {
        double d = 0.0, dg = 0.0;
        for (i = 0; i < SSC_NY; i++) d = fmax(d, fabs(y[i] - w->y[e][i]));
        if (guess != NULL)
            for (i = 0; i < SSC_NV; i++) dg = fmax(dg, fabs(guess[i] - w->s[e][i]));
        if (d <= best && (guess == NULL || dg <= SSC_WARM_RADIUS)) best = d, found = e;
    }
    *distance = best;
    return found;
}

/* Put the configuration of p at the front of the recent ones, in the place of entry `replaces`. */
static void remember(ssc_warm *w, const double y[SSC_NY], const ssc_gpoint *p, int replaces) {
    ssc_warm old = *w;
    int e, n = 1;
    memcpy(w->y[0], y, sizeof(w->y[0]));
    memcpy(w->s[0], p->s, sizeof(w->s[0]));
    memcpy(w->r[0], p->r, sizeof(w->r[0]));
    for (e = 0; e < old.n && n < SSC_WARM; e++) {
        if (e == replaces) continue;
        memcpy(w->y[n], old.y[e], sizeof(w->y[0]));
        memcpy(w->s[n], old.s[e], sizeof(w->s[0]));
        memcpy(w->r[n], old.r[e], sizeof(w->r[0]));
        n++;
    }
    w->n = n;
}

int ssc_gmodel_point_warm(ssc_warm *w, const double y[SSC_NY], const double *guess, ssc_gpoint *p) {
    double distance;
    const int near = nearest(w, y, guess, &distance);
    int i, j, continues;
    if (near >= 0 && distance == 0.0) { /* the same position: its configuration as it was closed */
        memcpy(p->s, w->s[near], sizeof(p->s));
        kinematics(p->s, p);
        return close_loops(y, p) == 0 ? point_terms(p) : -1;
    }
    if (near >= 0) { /* moved to y along its R = ds/dy, then Newton's method */
        for (i = 0; i < SSC_NV; i++) {
            double acc = 0.0;
            for (j = 0; j < SSC_NY; j++) acc += w->r[near][i][j] * (y[j] - w->y[near][j]);
            p->s[i] = w->s[near][i] + acc;
        }
        for (i = 0; i < SSC_NY; i++) p->s[ssc_platform[i]] = y[i];
        if (warm_newton(p) == 0) {
            if (point_terms(p) != 0) return -1;
            remember(w, y, p, near);
            return 0;
        }
    }
    memcpy(p->s, guess != NULL ? guess : ssc_qpos0, sizeof(p->s));
    if (close_loops(y, p) != 0 || point_terms(p) != 0) return -1;
    continues = guess == NULL;
    if (continues) remember(w, y, p, near);
    return 0;
}

void ssc_warm_init(ssc_warm *w) {
    const double home[SSC_NY] = {0.0};
    ssc_gpoint p;
    w->n = 0;
    ssc_gmodel_point_warm(w, home, NULL, &p);
    ssc_gmodel_point_warm(w, ssc_start, NULL, &p);
}

/* The acceleration at s'' = 0 of a point P moving with body b at the joint velocities sd, and its
 * velocity: a = sum_j sd_j d(col_j(P))/dt. */
static void point_bias(const ssc_gpoint *p, const double *sd, double omega_pre[SSC_NV][3],
                       double va[SSC_NV][3], int b, const double P[3], double acc[3]) {
    double v[3] = {0.0, 0.0, 0.0}, col[3];
    int c, i;
    for (c = 0; c < ssc_chain_len[b]; c++) {
        const int j = ssc_chain[b * SSC_NV + c];
        column(p, j, P, col);
        for (i = 0; i < 3; i++) v[i] += sd[j] * col[i];
    }
    acc[0] = acc[1] = acc[2] = 0.0;
    for (c = 0; c < ssc_chain_len[b]; c++) {
        const int j = ssc_chain[b * SSC_NV + c];
        double edot[3], t1[3], t2[3];
        cross(omega_pre[j], p->xaxis[j], edot); /* the axis turns with the frame carrying it */
        if (ssc_jnt_hinge[j]) {
            const double d[3] = {P[0] - p->xanchor[j][0], P[1] - p->xanchor[j][1], P[2] - p->xanchor[j][2]};
            const double dv[3] = {v[0] - va[j][0], v[1] - va[j][1], v[2] - va[j][2]};
            cross(edot, d, t1);
            cross(p->xaxis[j], dv, t2);
            for (i = 0; i < 3; i++) acc[i] += sd[j] * (t1[i] + t2[i]);
        } else {
            for (i = 0; i < 3; i++) acc[i] += sd[j] * edot[i];
        }
    }
}

/* Coriolis and centrifugal forces c (nv) at s' = sd (MuJoCo's qfrc_bias less gravity: Newton-Euler
 * at every body's com with the accelerations at s'' = 0), and the accelerations at s'' = 0 of
 * the connected points' differences on the kept rows (Phi_s' s'). */
static void bias(const ssc_gpoint *p, const double *sd, double c_out[SSC_NV], double phi_dot[SSC_NC]) {
    double omega_pre[SSC_NV][3], va[SSC_NV][3], acc_site[SSC_NSITE][3];
    int j, i, c, b, k, r;
    for (j = 0; j < SSC_NV; j++) { /* the frame carrying dof j: its angular velocity, its anchor's velocity */
        const int bj = ssc_dof_body[j];
        omega_pre[j][0] = omega_pre[j][1] = omega_pre[j][2] = 0.0;
        va[j][0] = va[j][1] = va[j][2] = 0.0;
        for (c = 0; c < ssc_dof_pos[j]; c++) {
            const int d = ssc_chain[bj * SSC_NV + c];
            double col[3];
            column(p, d, p->xanchor[j], col);
            for (k = 0; k < 3; k++) {
                va[j][k] += sd[d] * col[k];
                if (ssc_jnt_hinge[d]) omega_pre[j][k] += sd[d] * p->xaxis[d][k];
            }
        }
    }
    for (j = 0; j < SSC_NV; j++) c_out[j] = 0.0;
    for (b = 1; b < SSC_NB; b++) {
        double omega[3] = {0.0, 0.0, 0.0}, alpha[3] = {0.0, 0.0, 0.0}, a[3], f[3], tau[3], iw[3], ia[3], t[3];
        for (c = 0; c < ssc_chain_len[b]; c++) {
            const int d = ssc_chain[b * SSC_NV + c];
            double edot[3];
            if (!ssc_jnt_hinge[d]) continue;
            cross(omega_pre[d], p->xaxis[d], edot);
            for (k = 0; k < 3; k++) omega[k] += sd[d] * p->xaxis[d][k], alpha[k] += sd[d] * edot[k];
        }
        point_bias(p, sd, omega_pre, va, b, p->com[b], a);
        mat_vec(p->inertia[b], omega, iw);
        mat_vec(p->inertia[b], alpha, ia);
        cross(omega, iw, t);
        for (k = 0; k < 3; k++) f[k] = ssc_body_mass[b] * a[k], tau[k] = ia[k] + t[k];
        for (c = 0; c < ssc_chain_len[b]; c++) {
            const int d = ssc_chain[b * SSC_NV + c];
            double col[3];
            column(p, d, p->com[b], col);
            c_out[d] += dot3(col, f) + (ssc_jnt_hinge[d] ? dot3(p->xaxis[d], tau) : 0.0);
        }
    }
    for (i = 0; i < SSC_NSITE; i++) point_bias(p, sd, omega_pre, va, ssc_site_body[i], p->site[i], acc_site[i]);
    for (r = 0; r < SSC_NC; r++) {
        const int e = ssc_row_eq[r], ax = ssc_row_axis[r];
        phi_dot[r] = acc_site[2 * e][ax] - acc_site[2 * e + 1][ax];
    }
}

void ssc_gmodel_h(const ssc_gpoint *p, const double yd[SSC_NY], double h[SSC_NY]) {
    double sd[SSC_NV], c[SSC_NV], x[SSC_NC];
    int i, j;
    for (i = 0; i < SSC_NV; i++) { /* s' = R y' */
        double acc = 0.0;
        for (j = 0; j < SSC_NY; j++) acc += p->r[i][j] * yd[j];
        sd[i] = acc;
    }
    bias(p, sd, c, x);
    lu_solve(SSC_NOTHER, &p->lu[0][0], p->piv, x); /* R' y' = s'' at y'' = 0: s_o'' = -Phi_o^-1 Phi_s' s' */
    for (i = 0; i < SSC_NY; i++) { /* h = R^T (g0 - M R' y'), g0 = -c, eq. (5) */
        double acc = 0.0;
        for (j = 0; j < SSC_NV; j++) acc -= p->r[j][i] * c[j];
        for (j = 0; j < SSC_NOTHER; j++) acc += p->mr[ssc_other[j]][i] * x[j];
        h[i] = acc;
    }
}

void ssc_gmodel_f(const ssc_gpoint *p, const double yd[SSC_NY], double f[SSC_NY]) {
    double h[SSC_NY];
    int i, j, moving = 0;
    for (i = 0; i < SSC_NY; i++) moving |= yd[i] != 0.0;
    if (!moving) {
        for (i = 0; i < SSC_NY; i++) f[i] = 0.0; /* f(y, 0) = 0 */
        return;
    }
    ssc_gmodel_h(p, yd, h);
    for (i = 0; i < SSC_NY; i++) {
        double acc = 0.0;
        for (j = 0; j < SSC_NY; j++) acc += p->g[i][j] * h[j];
        f[i] = acc;
    }
}

void ssc_gmodel_acceleration(const ssc_gpoint *p, const double yd[SSC_NY], const double u[SSC_NU],
                             double acc[SSC_NY]) {
    double a[SSC_NY * SSC_NY], h[SSC_NY];
    int i, j, moving = 0;
    for (i = 0; i < SSC_NY; i++) moving |= yd[i] != 0.0;
    if (moving)
        ssc_gmodel_h(p, yd, h);
    else
        for (i = 0; i < SSC_NY; i++) h[i] = 0.0;
    for (i = 0; i < SSC_NY; i++) {
        double force = p->fg[i];
        for (j = 0; j < SSC_NU; j++) force += p->jac[j][i] * u[j]; /* F = F_g + J^T u, eq. (4) */
        acc[i] = h[i] + force;
    }
    memcpy(a, p->rmr, sizeof(a));
    ssc_solve_small(SSC_NY, a, acc, 1); /* eq. (5) */
}

void ssc_gmodel_solve_normal(const ssc_gpoint *p, const double b[SSC_NY], double x[SSC_NY]) {
    double a[SSC_NY * SSC_NY];
    int i, j, k;
    for (i = 0; i < SSC_NY; i++) {
        x[i] = b[i];
        for (j = 0; j < SSC_NY; j++) {
            double acc = 0.0;
            for (k = 0; k < SSC_NU; k++) acc += p->jac[k][i] * p->jac[k][j];
            a[i * SSC_NY + j] = acc;
        }
    }
    ssc_solve_small(SSC_NY, a, x, 1);
}

void ssc_gmodel_distribute(const ssc_gpoint *p, const double force[SSC_NY], double u[SSC_NU]) {
    double d[SSC_NY], l[SSC_NY];
    int i, j;
    for (i = 0; i < SSC_NY; i++) d[i] = force[i] - p->fg[i];
    ssc_gmodel_solve_normal(p, d, l); /* (J^T J)^-1 (F - F_g), eq. (6) */
    for (i = 0; i < SSC_NU; i++) {
        double acc = 0.0;
        for (j = 0; j < SSC_NY; j++) acc += p->jac[i][j] * l[j];
        u[i] = acc;
    }
}


void ssc_sensor_init(ssc_sensor *f, const ssc_warm *w) {
    memset(f, 0, sizeof(*f));
    memcpy(f->s, w->n > 0 ? w->s[0] : ssc_qpos0, sizeof(f->s)); /* ssc_warm_init leaves the start's in front */
}

/* The normal equations of the sensor's Gauss-Newton at p: lhs = Phi_f^T [Phi_f | Phi_q] (nf x nv) and
 * the transposed Jacobian jt = Phi_f^T (nf x nc). */
static void sensor_normal(const ssc_gpoint *p, double lhs[SSC_NFREE][SSC_NV], double jt[SSC_NFREE][SSC_NC]) {
    double phi[SSC_NC][SSC_NV];
    int i, j, r;
    constraint_jacobian(p, phi);
    for (i = 0; i < SSC_NFREE; i++) {
        for (r = 0; r < SSC_NC; r++) jt[i][r] = phi[r][ssc_free[i]];
        for (j = 0; j < SSC_NV; j++) { /* columns in the order [free | drive] */
            const int col = j < SSC_NFREE ? ssc_free[j] : ssc_drive[j - SSC_NFREE];
            double acc = 0.0;
            for (r = 0; r < SSC_NC; r++) acc += jt[i][r] * phi[r][col];
            lhs[i][j] = acc;
        }
    }
}

/* Long: the warm start, the alternating iteration and ds/dq at the solution in one loop, as the
 * Python model's forward kinematics runs them. */
int ssc_sensor_read(ssc_sensor *f, const double q[SSC_NU], double s[SSC_NV]) {
    ssc_gpoint p;
    double lhs[SSC_NFREE][SSC_NV], jt[SSC_NFREE][SSC_NC], lu[SSC_NFREE * SSC_NFREE], res[SSC_NC], step[SSC_NFREE];
    int piv[SSC_NFREE], it, i, j, r, fresh = 1;
    if (f->has_last) /* first-order prediction along ds/dq */
        for (i = 0; i < SSC_NV; i++) {
            double acc = 0.0;
            for (j = 0; j < SSC_NU; j++) acc += f->gain[i][j] * (q[j] - f->q[j]);
            s[i] = f->s[i] + acc;
        }
    else
        memcpy(s, f->s, sizeof(double) * SSC_NV);
    for (i = 0; i < SSC_NU; i++) s[ssc_drive[i]] = q[i];
    for (it = 0; it < MAX_NEWTON; it++) {
        double size = 0.0;
        kinematics(s, &p);
        residual(&p, res);
        if (fresh) { /* a new Jacobian and its normal equations; else the last ones confirm */
            sensor_normal(&p, lhs, jt);
            for (i = 0; i < SSC_NFREE; i++)
                for (j = 0; j < SSC_NFREE; j++) lu[i * SSC_NFREE + j] = lhs[i][j];
            if (lu_factor(SSC_NFREE, lu, piv) != 0) return -1;
        }
        for (i = 0; i < SSC_NFREE; i++) {
            double acc = 0.0;
            for (r = 0; r < SSC_NC; r++) acc += jt[i][r] * res[r];
            step[i] = acc;
        }
        lu_solve(SSC_NFREE, lu, piv, step);
        fresh = !fresh;
        for (i = 0; i < SSC_NFREE; i++) size = fmax(size, fabs(step[i]));
        if (!(size <= 1e8)) return -1;
        for (i = 0; i < SSC_NFREE; i++) s[ssc_free[i]] -= step[i];
        if (size <= STEP_TOLERANCE) {
            if (!(it == 0 && f->has_last)) { /* ds/dq at the solution: identity drive rows */
                memset(f->gain, 0, sizeof(f->gain));
                for (j = 0; j < SSC_NU; j++) {
                    double col[SSC_NFREE];
                    for (i = 0; i < SSC_NFREE; i++) col[i] = lhs[i][SSC_NFREE + j];
                    lu_solve(SSC_NFREE, lu, piv, col);
                    for (i = 0; i < SSC_NFREE; i++) f->gain[ssc_free[i]][j] = -col[i];
                    f->gain[ssc_drive[j]][j] = 1.0;
                }
            }
            memcpy(f->s, s, sizeof(f->s));
            memcpy(f->q, q, sizeof(f->q));
            f->has_last = 1;
            return 0;
        }
    }
    return -1;
}
