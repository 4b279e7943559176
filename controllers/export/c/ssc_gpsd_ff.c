/*
 * One step of the PSD with model feedforward for a robot given as an MJCF, every parameter baked
 * into ssc_params.h / ssc_params.c:
 *
 *   u(k) = sat( u_ff(k) + PID(e(k)) ),   e(k) = q_ref(w(k)) - q(k)
 *
 * The feedforward is the nominal model's inverse dynamics (4)-(6) of the reference at the middle
 * of the period the input is held over (the mean of samples k and k+1): F_ff = g^-1 (w'' - f(w, w')),
 * u_ff = distribute(w, F_ff). The drive references q_ref come from the loops closed at w(k)
 * (Newton's method from the last reference's configuration). The feedback is a decentralised PID
 * per drive with a filtered derivative (backward difference of the error) and anti-windup by
 * clamping.
 */
#include <math.h>
#include <string.h>

#include "ssc.h"
#include "ssc_gmodel.h"

#define K SSC_NY

void ssc_reset(ssc_controller *c) {
    memset(c, 0, sizeof(*c));
    ssc_warm_init(&c->warm);
}

int ssc_init(ssc_controller *c) {
    ssc_reset(c);
    return SSC_OK;
}

static double sign(double v) { return (double)((v > 0.0) - (v < 0.0)); }

/* The drive positions of the platform position y (the loops closed from the last reference's
 * configuration; a held reference reuses its configuration). 0, or -1. */
static int drive_reference(ssc_controller *c, const double y[K], double q_ref[SSC_NU]) {
    ssc_gpoint p;
    int i;
    if (c->has_ref && memcmp(y, c->last_ref, sizeof(c->last_ref)) == 0) {
        memcpy(q_ref, c->q_ref, sizeof(c->q_ref));
        return 0;
    }
    if (ssc_gmodel_point_warm(&c->warm, y, c->has_ref ? c->s_ref : NULL, &p) != 0) return -1;
    memcpy(c->s_ref, p.s, sizeof(c->s_ref));
    for (i = 0; i < SSC_NU; i++) q_ref[i] = p.s[ssc_drive[i]];
    memcpy(c->last_ref, y, sizeof(c->last_ref));
    memcpy(c->q_ref, q_ref, sizeof(c->q_ref));
    c->has_ref = 1;
    return 0;
}

/* Feedforward u_ff (nu): the inverse dynamics of (w, w', w'') (each k), eqs. (4)-(6). */
static int feedforward(ssc_controller *c, double mid[3][K], double u_ff[SSC_NU]) {
    ssc_gpoint p;
    double f[K], force[K], g[K * K];
    int i;
    if (ssc_gmodel_point_warm(&c->warm, mid[0], NULL, &p) != 0) return -1;
    ssc_gmodel_f(&p, mid[1], f); /* eq. (5) */
    for (i = 0; i < K; i++) force[i] = mid[2][i] - f[i];
    memcpy(g, p.g, sizeof(g));
    if (ssc_solve_small(K, g, force, 1) != 0) return -1; /* F = g^-1 (y'' - f) */
    ssc_gmodel_distribute(&p, force, u_ff);             /* eq. (6), gravity included */
    return 0;
}

int ssc_step(ssc_controller *c, const double q[SSC_NQ], const double *w, const double *wd, const double *wdd,
             double u[SSC_NU]) {
    const double ts = SSC_TS, alpha = SSC_ALPHA, kp = SSC_KP, ki = SSC_KI, kd = SSC_KD;
    const double *nxt[3];
    double mid[3][K], u_ff[SSC_NU], q_ref[SSC_NU], e[SSC_NU], d[SSC_NU], i_new[SSC_NU], uu[SSC_NU], prev[K];
    int i, j;
    nxt[0] = w, nxt[1] = wd, nxt[2] = wdd; /* w(k+1), w'(k+1), w''(k+1) */
    for (i = 0; i < SSC_NQ; i++)
        if (!isfinite(q[i])) return SSC_ERR_READING;
    if (!c->has_prev) /* runs start at rest on the reference */
        for (j = 0; j < 3; j++) memcpy(c->prev[j], nxt[j], sizeof(c->prev[j]));
    for (j = 0; j < 3; j++)
        for (i = 0; i < K; i++) mid[j][i] = 0.5 * (c->prev[j][i] + nxt[j][i]);
    memcpy(prev, c->prev[0], sizeof(prev));
    for (j = 0; j < 3; j++) memcpy(c->prev[j], nxt[j], sizeof(c->prev[j]));
    c->has_prev = 1;
    if (feedforward(c, mid, u_ff) != 0) return SSC_ERR_REACH;
    for (i = 0; i < SSC_NU; i++)
        if (!isfinite(u_ff[i])) return SSC_ERR_NONFINITE;
    if (drive_reference(c, prev, q_ref) != 0) return SSC_ERR_REACH; /* the present sample w(k) */
    for (i = 0; i < SSC_NU; i++) {
        const double ei = q_ref[i] - q[i], epi = c->known ? c->e_prev[i] : ei;
        const double de = (ei - epi) / ts; /* backward difference */
        e[i] = ei;
        d[i] = alpha * c->d[i] + (1.0 - alpha) * kd * de; /* filtered D */
        i_new[i] = c->integ[i] + ki * ts * ei;
        uu[i] = u_ff[i] + kp * ei + i_new[i] + d[i];
        if (SSC_ANTI_WINDUP && fabs(uu[i]) > ssc_force_limit[i] && sign(uu[i]) == sign(ei)) {
            i_new[i] = c->integ[i]; /* clamping: hold the integrator */
            uu[i] = u_ff[i] + kp * ei + i_new[i] + d[i];
        }
    }
    for (i = 0; i < SSC_NU; i++) {
        c->d[i] = d[i], c->integ[i] = i_new[i], c->e_prev[i] = e[i];
        u[i] = fmin(fmax(uu[i], -ssc_force_limit[i]), ssc_force_limit[i]);
    }
    c->known = 1;
    for (i = 0; i < SSC_NU; i++)
        if (!isfinite(u[i])) return SSC_ERR_NONFINITE;
    return SSC_OK;
}
