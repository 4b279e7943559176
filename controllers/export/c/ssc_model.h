/* Sliding Star's nominal model in closed form: the reduced model (2)-(6) at a platform position,
 * the inverse kinematics of the legs and the forward kinematics of the platform sensor.
 * Plain C99, libm only; the constants are those of ssc_params.c (generated from the nominal MJCF).
 * Units: positions [m], velocities [m/s], forces [N]. */
#ifndef SSC_MODEL_H
#define SSC_MODEL_H

/* The model terms at one platform position y = (x, z). */
typedef struct {
    double q[3];        /* drive positions (inverse kinematics) [m] */
    double jq[3][2];    /* rows of R for the drives, J = dq/dy [-], eq. (2) */
    double jphi[3][2];  /* rows of R for the arms, dphi/dy [rad/m], eq. (2) */
    double kv[3][2];    /* R^T (g0 - M R' y') = sum_i kv_i (jphi_i . y')^2 [kg m], eq. (3) */
    double m11, m12, m22; /* R^T M R [kg], eq. (3) */
    double g11, g12, g22; /* g(y) = (R^T M R)^-1 [1/kg], eq. (5) */
    double fg0, fg1;      /* F_g [N], eq. (4) */
} ssc_terms;

/* The terms at y = (x, z): 0, or 1 + the index of the arm that cannot reach y. */
int ssc_model_terms(double x, double z, ssc_terms *t);
/* f(y, y') of (5) at y' = (v0, v1) [m/s^2]. */
void ssc_model_f(const ssc_terms *t, double v0, double v1, double out[2]);
/* Minimum-norm drive forces u (3) [N] for the resultant F = (f0, f1) [N], eq. (6):
 * u = J (J^T J)^-1 (F - F_g), gravity compensation included. */
void ssc_model_distribute(const ssc_terms *t, double f0, double f1, double u[3]);
/* J (J^T J)^-1 J^T u: the part of drive forces u (3) that moves the platform, in place. */
void ssc_model_project_range(const ssc_terms *t, double u[3]);
/* y'' [m/s^2] at y' = (v0, v1) under drive forces u (3) [N], eqs. (4)-(5). */
void ssc_model_acceleration(const ssc_terms *t, double v0, double v1, const double u[3], double out[2]);
/* The resultant F [N] giving y'' = (a0, a1) at y' = (v0, v1), from (5): R^T M R y'' - h. */
void ssc_model_inverse_dynamics(const ssc_terms *t, double v0, double v1, double a0, double a1, double out[2]);
/* Drive positions q (3) [m] of y = (x, z): 0, or 1 + the index of the arm out of reach. */
int ssc_inverse_kinematics(double x, double z, double q[3]);
/* Platform position y (2) [m] from drive positions q (3) [m] (the sensor's forward kinematics:
 * radical centre, then Gauss-Newton): 0, or -1 (no finite result). */
int ssc_forward_kinematics(const double q[3], double y[2]);

#endif /* SSC_MODEL_H */
