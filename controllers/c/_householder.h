/*
 * The orthogonal-triangular decomposition of a small matrix in plain C (the algorithm of LAPACK's
 * dgeqr2): header only, no Python API, no allocation, libm only. The stage matrices of the Riccati
 * recursion (_riccati.h) and, where no LAPACK is given, the stacked system of the QP (_qp.h) are
 * factorised by it; sliding-star export-c copies this file into the exported C (ssc_householder.h).
 */
#ifndef SLIDING_STAR_HOUSEHOLDER_H
#define SLIDING_STAR_HOUSEHOLDER_H

#include <math.h>
#include <stddef.h>

/* In-place Householder QR of the column-major m x n matrix a (leading dimension lda): reflectors
 * H = I - tau v v^T with v(0) = 1, beta = -sign(alpha) ||x|| (LAPACK's convention); the upper
 * triangle of the first min(m, n) rows becomes R, the reflectors are left below the diagonal and
 * tau discarded. Columns beyond the first min(m, n) are transformed too: for [S | r] the last
 * column becomes Q^T r. */
static void householder_qr(int m, int n, double *a, int lda) {
    const int k = m < n ? m : n;
    for (int j = 0; j < k; j++) {
        double *v = a + (size_t)j * lda;
        double s = 0.0;
        for (int i = j + 1; i < m; i++) s += v[i] * v[i];
        if (s == 0.0) continue; /* column already triangular: H = I */
        const double alpha = v[j];
        const double beta = -copysign(sqrt(alpha * alpha + s), alpha);
        const double tau = (beta - alpha) / beta;
        const double scale = 1.0 / (alpha - beta);
        for (int i = j + 1; i < m; i++) v[i] *= scale; /* v = [1; x / (alpha - beta)] */
        v[j] = beta;
        for (int c = j + 1; c < n; c++) { /* a_c -= tau v (v^T a_c) */
            double *ac = a + (size_t)c * lda;
            double dot = ac[j];
            for (int i = j + 1; i < m; i++) dot += v[i] * ac[i];
            dot *= tau;
            ac[j] -= dot;
            for (int i = j + 1; i < m; i++) ac[i] -= dot * v[i];
        }
    }
}

#endif /* SLIDING_STAR_HOUSEHOLDER_H */
