/* The velocity part of the GPC's difference linearization (7)-(8) on Sliding Star's model in closed
 * form (_closed_form.h), in plain C: shared by the controllers' compiled GPC step
 * (_kernels_prediction.h) and the exported C of sliding-star export-c, which copies this file
 * (ssc_linearization.h). */
#ifndef SLIDING_STAR_LINEARIZATION_H
#define SLIDING_STAR_LINEARIZATION_H

#include <math.h>

#include "_closed_form.h"

/* a2 of (7)-(8) at y' = (v0, v1), row-major, from f_x = f(y, y'): the differences of
 * linearization.difference_linearization for two velocities, zeros treated the same way. */
static void velocity_matrix_2(const Terms *t, double v0, double v1, const double f_x[2], double eps, double a2[4]) {
    double lo[2] = {0.0, 0.0}, hi[2];
    /* Column 0: f(y, y'_0, y'_1) - f(y, 0, y'_1), divided by y'_0 (or eps), eq. (8). */
    if (v1 != 0.0) terms_f(t, 0.0, v1, lo); /* f(y, 0) = 0 */
    if (fabs(v0) < eps) {
        terms_f(t, eps, v1, hi);
        a2[0] = (hi[0] - lo[0]) / eps, a2[2] = (hi[1] - lo[1]) / eps;
    } else {
        a2[0] = (f_x[0] - lo[0]) / v0, a2[2] = (f_x[1] - lo[1]) / v0;
    }
    /* Column 1: f(y, 0, y'_1) - f(y, 0, 0), divided by y'_1 (or eps), eq. (8). */
    if (fabs(v1) < eps) {
        terms_f(t, 0.0, eps, hi);
        a2[1] = hi[0] / eps, a2[3] = hi[1] / eps;
    } else {
        a2[1] = lo[0] / v1, a2[3] = lo[1] / v1;
    }
}

#endif /* SLIDING_STAR_LINEARIZATION_H */
