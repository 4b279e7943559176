/* The GPC's linearized model: the differences (7)-(9), its series, the prediction (10)-(12), (14), the delayed state.
 * Part of sliding_star.controllers._kernels: included once by _kernels.c, after the parts before it. */
#include "_linearization.h" /* velocity_matrix_2: a2 of (7)-(8), shared with the exported C */

/* The series of controllers.predictor: alpha = A2 Ts (row-major), its trace and determinant, and the
 * series order; 0, or -1 if N |alpha| > SERIES_RADIUS. Shared by markov and discrete_model. */
static int series(const GPCObject *self, const double a2[4], double al[4], double *tr, double *det, int *order) {
    const double ts = self->ts;
    al[0] = a2[0] * ts, al[1] = a2[1] * ts, al[2] = a2[2] * ts, al[3] = a2[3] * ts;
    const double radius = fmax(fabs(al[0]) + fabs(al[2]), fabs(al[1]) + fabs(al[3]));
    if (!(radius * self->n <= SERIES_RADIUS)) return -1;
    *tr = al[0] + al[3];
    *det = al[0] * al[3] - al[1] * al[2];
    /* Series order: smallest K with (N |alpha|)^(K+1) / (K+1)! < 1e-17 (the terms left out). */
    const double x = radius * self->n;
    int k = 0;
    double term = x;
    while (k < SERIES_ORDER && term > 1e-17) {
        k += 1;
        term *= x / (k + 1);
    }
    *order = k;
    return 0;
}

/* The closed-form prediction of controllers.predictor: free response (N, 2) into free, the Markov parameters H_j and
 * their running sums into h and h_sum (h_sum only if N_u < N), stored by input column:
 * h[c 2N + 2(j-1) + r] = H_j[r][c] (the columns of G, eq. (12)). 0, or -1 beyond the radius. */
static int markov(GPCObject *self, const double a2[4], const double bg[2][3], const double d[2],
                  const double y[2], const double d1[2], double *free, double *h, double *h_sum) {
    const double ts = self->ts;
    const int n = self->n, nu = self->nu, width = 2 + 2 * nu;
    double al[4], tr, det;
    int order;
    if (series(self, a2, al, &tr, &det, &order) != 0) return -1;
    const double a11 = al[0], a12 = al[1], a21 = al[2], a22 = al[3];
    /* Basis rows: [j-term; constant; alpha (scaled d, Ts^2 Bg); (scaled d, Ts^2 Bg)]. */
    const double t2 = ts * ts;
    const double ds0 = self->incremental ? t2 * d[0] : ts * d[0], ds1 = self->incremental ? t2 * d[1] : ts * d[1];
    double basis[4][8];
    memset(basis, 0, sizeof(basis));
    if (self->incremental) basis[0][0] = ts * d1[0], basis[0][1] = ts * d1[1];
    basis[1][0] = y[0], basis[1][1] = y[1];
    basis[2][0] = a11 * ds0 + a12 * ds1, basis[2][1] = a21 * ds0 + a22 * ds1;
    basis[3][0] = ds0, basis[3][1] = ds1;
    for (int c = 0; c < nu; c++) {
        const double r0 = t2 * bg[0][c], r1 = t2 * bg[1][c];
        basis[2][2 + c] = a11 * r0 + a12 * r1;
        basis[2][2 + nu + c] = a21 * r0 + a22 * r1;
        basis[3][2 + c] = r0;
        basis[3][2 + nu + c] = r1;
    }
    /* Cayley-Hamilton: alpha^m = p_m alpha + q_m I; rows of the coefficients times the basis. */
    double *prod = self->scratch; /* (order + 3, width) */
    for (int c = 0; c < width; c++) {
        prod[0 * width + c] = basis[0][c];
        prod[1 * width + c] = basis[1][c];
        prod[2 * width + c] = basis[3][c];
    }
    double p = 0.0, q = 1.0;
    for (int k = 1; k <= order; k++) {
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn;
        for (int c = 0; c < width; c++) prod[(2 + k) * width + c] = p * basis[2][c] + q * basis[3][c];
    }
    /* All N blocks: every block is a alpha + b I, eqs. (11)-(12), (14). */
    const int kk = order + 3, stride = SERIES_ORDER + 3;
    const double *coef = self->coef;
    for (int i = 0; i < n; i++) { /* free response rows: columns 0, 1 */
        double s0 = 0.0, s1 = 0.0;
        const double *row = coef + (size_t)i * stride;
        for (int r = 0; r < kk; r++) {
            s0 += row[r] * prod[r * width];
            s1 += row[r] * prod[r * width + 1];
        }
        free[2 * i] = s0, free[2 * i + 1] = s1;
    }
    const int blocks = self->n_u < n ? 2 : 1;
    for (int part = 0; part < blocks; part++) {
        double *out = part == 0 ? h : h_sum;
        for (int i = 0; i < n; i++) {
            const double *row = coef + (size_t)((1 + part) * n + i) * stride;
            double acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; /* H_(i+1) row-major (2, nu) */
            for (int r = 0; r < kk; r++) {
                const double a = row[r], *pr = prod + r * width + 2;
                for (int c = 0; c < 2 * nu; c++) acc[c] += a * pr[c];
            }
            for (int c = 0; c < nu; c++) {
                out[(size_t)c * 2 * n + 2 * i] = acc[c];
                out[(size_t)c * 2 * n + 2 * i + 1] = acc[nu + c];
            }
        }
    }
    return 0;
}

/* The ZOH model (10) in closed form from the same series: A (4, 4) and B (4, nu) of the ZOH model (10) in closed form,
 * A = [[I, Ts phi1], [0, exp(alpha)]], B = [[Ts^2 phi2 Bg], [Ts phi1 Bg]]; 0, or -1 beyond the
 * radius (where markov declines too). */
static int discrete_model(const GPCObject *self, const double a2[4], const double bg[2][3], double a[4][4],
                          double b[4][3]) {
    const double ts = self->ts;
    const int nu = self->nu;
    double al4[4], tr, det;
    int order;
    if (series(self, a2, al4, &tr, &det, &order) != 0) return -1;
    const double a11 = al4[0], a12 = al4[1], a21 = al4[2], a22 = al4[3];
    /* exp(alpha), phi1, phi2 = sum c_m alpha^m, alpha^m = p_m alpha + q_m I. */
    double sa[3] = {0.0, 0.0, 0.0}, si[3] = {0.0, 0.0, 0.0};
    double p = 0.0, q = 1.0, fact = 1.0;
    for (int m = 0; m <= order; m++) {
        const double c[3] = {1.0 / fact, 1.0 / (fact * (m + 1)), 1.0 / (fact * (m + 1) * (m + 2))};
        for (int r = 0; r < 3; r++) {
            sa[r] += c[r] * p;
            si[r] += c[r] * q;
        }
        const double pn = tr * p + q, qn = -det * p;
        p = pn, q = qn, fact = fact * (m + 1);
    }
    const double al[2][2] = {{a11, a12}, {a21, a22}};
    double e[2][2], phi1[2][2], phi2[2][2];
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            const double id = i == j ? 1.0 : 0.0;
            e[i][j] = sa[0] * al[i][j] + si[0] * id;
            phi1[i][j] = sa[1] * al[i][j] + si[1] * id;
            phi2[i][j] = sa[2] * al[i][j] + si[2] * id;
        }
    memset(a, 0, 16 * sizeof(double));
    for (int i = 0; i < 2; i++) {
        a[i][i] = 1.0;
        for (int j = 0; j < 2; j++) {
            a[i][2 + j] = ts * phi1[i][j];
            a[2 + i][2 + j] = e[i][j];
        }
        for (int c = 0; c < nu; c++) {
            b[i][c] = ts * ts * (phi2[i][0] * bg[0][c] + phi2[i][1] * bg[1][c]);
            b[2 + i][c] = ts * (phi1[i][0] * bg[0][c] + phi1[i][1] * bg[1][c]);
        }
    }
    return 0;
}

/* The state model of the criterion, packed row-major: A (nx, nx), B (nx, nu) of (10) (nx = 4), or of the
 * incremental model (14) built from them (nx = 6). */
static void state_model(const GPCObject *self, const double a[4][4], const double b[4][3], double *ap, double *bp) {
    const int nu = self->nu, nx = self->incremental ? 6 : 4;
    memset(ap, 0, (size_t)nx * nx * sizeof(double));
    if (self->incremental) { /* eq. (14): [[I, C A Ts], [0, A]], [[C B], [B / Ts]] */
        ap[0 * nx + 0] = ap[1 * nx + 1] = 1.0;
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 4; j++) ap[i * nx + 2 + j] = a[i][j] * self->ts;
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++) ap[(2 + i) * nx + 2 + j] = a[i][j];
        for (int c = 0; c < nu; c++) {
            bp[0 * nu + c] = b[0][c], bp[1 * nu + c] = b[1][c];
            for (int i = 0; i < 4; i++) bp[(2 + i) * nu + c] = b[i][c] / self->ts;
        }
    } else {
        for (int i = 0; i < 4; i++) {
            for (int j = 0; j < 4; j++) ap[i * nx + j] = a[i][j];
            for (int c = 0; c < nu; c++) bp[i * nu + c] = b[i][c];
        }
    }
}

/* DelayCompensation.present_state: X(k) from the delayed state x (4 or 6,) and the inputs designed
 * since (past: rows oldest first, zeros before the first step), X(j+1) = A X(j) + B v(j),
 * eq. (10) or (14), with the packed state model (ap, bp). In place. */
static void present_state(const GPCObject *self, const double *ap, const double *bp, const double *past, int rows,
                          double *x) {
    const int nu = self->nu, nx = self->incremental ? 6 : 4;
    for (int r = 0; r < rows; r++) {
        const double *v = past + (size_t)r * nu;
        double xn[6];
        for (int i = 0; i < nx; i++) {
            double s = 0.0;
            for (int j = 0; j < nx; j++) s += ap[i * nx + j] * x[j];
            double t = 0.0;
            for (int c = 0; c < nu; c++) t += bp[i * nu + c] * v[c];
            xn[i] = s + t;
        }
        memcpy(x, xn, (size_t)nx * sizeof(double));
    }
}
