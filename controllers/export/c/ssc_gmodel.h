/* The nominal model of a robot given as an MJCF (a kinematic tree of hinge and slide joints, body
 * inertias, <connect> loop closures between sites, gravity), in independent coordinates, plain
 * C99: the loops closed by Newton's method, R = ds/dy (2), R^T M R (3), F_g and R^T T (4), the
 * velocity term of (5), the distribution (6), and the platform sensor's forward kinematics.
 * The constants are those of ssc_params.c (generated from the compiled MJCF). Units: SI
 * (m, rad, N, N m). */
#ifndef SSC_GMODEL_H
#define SSC_GMODEL_H

#include "ssc_params.h"

#define SSC_NOTHER (SSC_NV - SSC_NY) /* coordinates other than the platform's */
#define SSC_NFREE (SSC_NV - SSC_NU)  /* coordinates other than the drives' */

/* The velocity-free terms at one platform position, the loops closed. */
typedef struct {
    double s[SSC_NV];                       /* joint coordinates [m, rad] */
    double xpos[SSC_NB][3], xmat[SSC_NB][9]; /* body frames */
    double xaxis[SSC_NV][3], xanchor[SSC_NV][3]; /* joint axes and anchors */
    double com[SSC_NB][3], inertia[SSC_NB][9];   /* body com and inertia in the world frame */
    double site[SSC_NSITE][3];              /* connected points */
    double lu[SSC_NOTHER][SSC_NOTHER];      /* LU of Phi_s's other columns */
    int piv[SSC_NOTHER];
    double r[SSC_NV][SSC_NY];               /* R = ds/dy, eq. (2) */
    double mr[SSC_NV][SSC_NY];              /* M R */
    double rmr[SSC_NY][SSC_NY], g[SSC_NY][SSC_NY]; /* R^T M R (3) and its inverse g (5) */
    double fg[SSC_NY];                      /* F_g = R^T g_r, eq. (4) */
    double jac[SSC_NU][SSC_NY];             /* J with R^T T = J^T, eq. (4) */
} ssc_gpoint;

/* The recent closed configurations the loop closures start from (warm starts), newest first. */
#define SSC_WARM 4            /* configurations kept */
#define SSC_WARM_RADIUS 0.02  /* largest coordinate change [m, rad] a warm start bridges */
typedef struct {
    int n;
    double y[SSC_WARM][SSC_NY], s[SSC_WARM][SSC_NV], r[SSC_WARM][SSC_NV][SSC_NY];
} ssc_warm;

/* The terms at the platform position y, the loops closed by Newton's method from `guess` (nv; its
 * platform coordinates replaced by y). 0, or -1 (no closure: out of reach or singular). */
int ssc_gmodel_point(const double y[SSC_NY], const double guess[SSC_NV], ssc_gpoint *p);
/* The terms at y with the warm starts of the Python model: the nearest recent configuration
 * within SSC_WARM_RADIUS (and of `guess`, if not NULL) moved along its R, then Newton's method
 * while the residual halves; else Newton's method from `guess` (or qpos0). 0, or -1. */
int ssc_gmodel_point_warm(ssc_warm *w, const double y[SSC_NY], const double *guess, ssc_gpoint *p);
/* The warm starts a run begins with: home (y = 0) and the run's first platform position ssc_start. */
void ssc_warm_init(ssc_warm *w);
/* h = R^T (g0 - M R' y') (k) [N, N m] at the platform velocity yd (k), eqs. (3), (5). */
void ssc_gmodel_h(const ssc_gpoint *p, const double yd[SSC_NY], double h[SSC_NY]);
/* f(y, y') = g h of (5) [m/s^2, rad/s^2]; zero at y' = 0. */
void ssc_gmodel_f(const ssc_gpoint *p, const double yd[SSC_NY], double f[SSC_NY]);
/* y'' under drive inputs u (nu): (R^T M R)^-1 (h + F_g + J^T u), eqs. (4)-(5). */
void ssc_gmodel_acceleration(const ssc_gpoint *p, const double yd[SSC_NY], const double u[SSC_NU],
                             double acc[SSC_NY]);
/* x = (J^T J)^-1 b (k) for b (k): the normal equations of the distribution (6). */
void ssc_gmodel_solve_normal(const ssc_gpoint *p, const double b[SSC_NY], double x[SSC_NY]);
/* Minimum-norm drive inputs u (nu) for the resultant F (k), eq. (6): J (J^T J)^-1 (F - F_g). */
void ssc_gmodel_distribute(const ssc_gpoint *p, const double force[SSC_NY], double u[SSC_NU]);
/* The platform sensor's state between readings: the last configuration, its ds/dq and drive positions. */
typedef struct {
    int has_last;
    double s[SSC_NV], gain[SSC_NV][SSC_NU], q[SSC_NU];
} ssc_sensor;

/* The sensor's first guess: the loops closed at the run's first platform position (from w). */
void ssc_sensor_init(ssc_sensor *f, const ssc_warm *w);
/* The configuration s (nv) of the drive positions q (nu) as the Python model's forward kinematics
 * computes it: from the last solution moved along ds/dq, Gauss-Newton steps alternately with a new
 * Jacobian and with the last one (the kinematics alone), until the step is below 1e-13. 0 or -1. */
int ssc_sensor_read(ssc_sensor *f, const double q[SSC_NU], double s[SSC_NV]);

/* Solve a (n x n, row-major, overwritten by its LU) x = b in place by Gaussian elimination with
 * partial pivoting; 0, or -1 if singular. */
int ssc_solve_small(int n, double *a, double *b, int nrhs);

#endif /* SSC_GMODEL_H */
