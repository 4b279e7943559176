/*
 * The exported controller step: its state, and init, reset and step.
 *
 * Sample conventions (those of the Python controller it was exported from): the step at sampling
 * instant k receives the drive encoder readings q(k) and the reference window w(k+1) ... w(k+N)
 * (N = SSC_N rows of SSC_NY platform coordinates, row-major; past the end of a reference its
 * last sample repeated) and returns the drive forces u(k) (SSC_NU) [N], to be held by the drives
 * over [k Ts, (k+1) Ts) (N or N m). Velocities are not measured: the first step after init or reset is
 * taken at rest. Every parameter is in ssc_params.h / ssc_params.c (generated); the controller
 * keeps every array it needs in ssc_controller (no allocation): declare one (static storage or on
 * the stack, sizeof(ssc_controller) bytes) per controller.
 */
#ifndef SSC_H
#define SSC_H

#include "ssc_params.h"
#if SSC_GENERIC
#include "ssc_gmodel.h"
#endif

/* Return codes of ssc_step (0: u holds the drive inputs; otherwise u is not written: stop the run
 * or reset the controller). */
enum {
    SSC_OK = 0,
    SSC_ERR_READING = -1,   /* encoder readings not finite, or no platform position from them */
    SSC_ERR_REACH = -2,     /* a position out of reach of an arm (the loops do not close) */
    SSC_ERR_SERIES = -3,    /* the linearized model beyond the radius of the closed-form prediction */
    SSC_ERR_RANK = -4,      /* the criterion's stacked system possibly rank deficient */
    SSC_ERR_QP = -5,        /* the bounded criterion has no optimum */
    SSC_ERR_NONFINITE = -6  /* non-finite drive forces */
};

#if SSC_KIND_GPC
typedef struct {
    int n_hist;                          /* platform positions measured so far (up to 2) */
    double y1[SSC_NY], y2[SSC_NY];       /* y(k-1), y(k-2) [m, rad] */
    int n_vel;                           /* velocity estimates so far (up to 2) */
    double p1[SSC_NY], p2[SSC_NY];       /* the estimator's p(k-1), p(k-2) */
    double a_prev[SSC_NY], dist[SSC_NY]; /* model acceleration over the period before; d(k) */
    double vel[SSC_NY], increment[SSC_NY]; /* the estimate v(k) and v(k) - v(k-1) */
    int has_applied;                     /* 1 once an input was commanded */
    double applied[SSC_NU];              /* u(k-1) as the drives apply it (clipped) */
    double action[SSC_NDESIGN];          /* incremental GPC: the accumulated designed quantity u(k-1) */
    double w[SSC_N * SSC_NY];            /* the reference window of this step */
    double v[SSC_COLS];                  /* designed moves of this step */
    double ric_work[SSC_RIC_WORK];       /* Riccati recursion's workspace */
#if SSC_GENERIC
    ssc_warm warm;                       /* the model's recent closed configurations (warm starts) */
    int has_model;                       /* 1 once the model was evaluated */
    double s_model[SSC_NV];              /* joint coordinates of the last model evaluation */
    double s_sensor[SSC_NV];             /* joint coordinates of the last reading */
    ssc_sensor sensor;                   /* the platform sensor's warm start */
#endif
#if SSC_BOUNDED
    int n_active;                        /* the active set kept between steps (warm start) */
    int active[SSC_COLS], upper[SSC_COLS];
    double lb[SSC_COLS], ub[SSC_COLS];   /* the box on the designed drive forces */
    double z[2 * SSC_N * SSC_NY * SSC_NDESIGN]; /* Markov parameters and their running sums */
    double free_resp[SSC_NY * SSC_N];    /* free response */
    double scratch[(SSC_SERIES_ORDER + 3) * (2 + 2 * SSC_NDESIGN)];
    double aug[SSC_M * (SSC_COLS + 1)];  /* the stacked system (19), then its QR */
    double qp_work[SSC_QP_DOUBLES];
    double qp_x[SSC_COLS], qp_mult[SSC_COLS];
    int qp_iwork[SSC_COLS];
#endif
} ssc_controller;
#else /* PSD with model feedforward */
typedef struct {
    int has_prev;                        /* 1 once a reference sample was seen */
    double prev[3][SSC_NY];              /* w(k), w'(k), w''(k): the previous window's first sample */
    int known;                           /* 1 once e(k-1) is known */
    double d[SSC_NU], integ[SSC_NU], e_prev[SSC_NU]; /* filtered D, integrator I, e(k-1) */
#if SSC_GENERIC
    ssc_warm warm;                       /* the model's recent closed configurations (warm starts) */
    double s_ref[SSC_NV];                /* joint coordinates of the last drive reference (warm start) */
    int has_ref;                         /* 1 once s_ref holds a reference's configuration */
    double last_ref[SSC_NY], q_ref[SSC_NU]; /* the last reference position and its drive positions */
#endif
} ssc_controller;
#endif

/* Prepare a controller (the state of a run at rest); SSC_OK. */
int ssc_init(ssc_controller *c);
/* Forget the past: the next step is the first of a run (at rest). */
void ssc_reset(ssc_controller *c);
/* One step: q (SSC_NQ) [m] the encoder readings at k; w, wd, wdd (SSC_N x SSC_NY, row-major) the
 * reference positions [m], velocities [m/s] and accelerations [m/s^2] at k+1 ... k+N (wd and wdd
 * are read by the PSD with feedforward only; the GPC takes NULL); u (SSC_NU) the drive forces
 * [N]. Returns SSC_OK or one of the negative codes above. */
int ssc_step(ssc_controller *c, const double q[SSC_NQ], const double *w, const double *wd, const double *wdd,
             double u[SSC_NU]);
/* A one-line description of a return code. */
const char *ssc_error_text(int code);

#endif /* SSC_H */
