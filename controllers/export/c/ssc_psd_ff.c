/*
 * One step of the PSD with model feedforward for Sliding Star, every parameter baked into
 * ssc_params.h / ssc_params.c:
 *
 *   u(k) = sat( u_ff(k) + PID(e(k)) ),   e(k) = IK(w(k)) - q(k)
 *
 * The feedforward is the nominal model's inverse dynamics (4)-(6) of the reference at the middle
 * of the period the force is held over (the mean of samples k and k+1):
 * F_ff = R^T M R w'' - h(w, w'), u_ff = distribute(w, F_ff) (minimum norm, gravity included).
 * The feedback is a decentralised PID per drive with a filtered derivative (backward difference
 * of the error) and anti-windup by clamping (the integration step undone while the output
 * saturates and the error would drive it further out).
 */
#include <math.h>
#include <string.h>

#include "ssc.h"
#include "ssc_closed_form.h" /* the model in closed form: the compiled kernels' own C */

void ssc_reset(ssc_controller *c) { memset(c, 0, sizeof(*c)); }

int ssc_init(ssc_controller *c) {
    ssc_reset(c);
    return SSC_OK;
}

static double sign(double v) { return (double)((v > 0.0) - (v < 0.0)); }

int ssc_step(ssc_controller *c, const double q[SSC_NQ], const double *w, const double *wd, const double *wdd,
             double u[SSC_NU]) {
    const double ts = SSC_TS, alpha = SSC_ALPHA, kp = SSC_KP, ki = SSC_KI, kd = SSC_KD;
    const double *nxt[3];
    double mid[3][SSC_NY], force[2], u_ff[3], q_ref[3], e[3], d[3], i_new[3], uu[3];
    Terms t;
    int i, j;
    nxt[0] = w, nxt[1] = wd, nxt[2] = wdd; /* w(k+1), w'(k+1), w''(k+1) */
    for (i = 0; i < 3; i++)
        if (!(isfinite(q[i]))) return SSC_ERR_READING;
    if (!c->has_prev) /* runs start at rest on the reference */
        for (j = 0; j < 3; j++) memcpy(c->prev[j], nxt[j], sizeof(c->prev[j]));
    for (j = 0; j < 3; j++)
        for (i = 0; i < SSC_NY; i++) mid[j][i] = 0.5 * (c->prev[j][i] + nxt[j][i]);
    /* Feedforward: the inverse dynamics of the reference at the middle of the period, eqs. (4)-(6). */
    if (model_terms(&ssc_model, mid[0][0], mid[0][1], &t) != 0) return SSC_ERR_REACH;
    terms_inverse_dynamics(&t, mid[1][0], mid[1][1], mid[2][0], mid[2][1], force); /* eq. (5) */
    terms_distribute(&t, force[0], force[1], u_ff);                                  /* eq. (6) */
    if (!isfinite(u_ff[0] + u_ff[1] + u_ff[2])) return SSC_ERR_NONFINITE;
    /* Feedback on the drive references of the present sample w(k). */
    if (model_inverse_kinematics(&ssc_model, c->prev[0][0], c->prev[0][1], q_ref) != 0) return SSC_ERR_REACH;
    for (i = 0; i < 3; i++) {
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
    for (i = 0; i < 3; i++) {
        c->d[i] = d[i], c->integ[i] = i_new[i], c->e_prev[i] = e[i];
        u[i] = fmin(fmax(uu[i], -ssc_force_limit[i]), ssc_force_limit[i]);
    }
    c->known = 1;
    for (j = 0; j < 3; j++) memcpy(c->prev[j], nxt[j], sizeof(c->prev[j]));
    c->has_prev = 1;
    if (!isfinite(u[0] + u[1] + u[2])) return SSC_ERR_NONFINITE;
    return SSC_OK;
}
