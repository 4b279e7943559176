/* Householder QR (ssc_qr.h). */
#include <math.h>
#include <stddef.h>

#include "ssc_qr.h"

void ssc_householder(int m, int n, double *a, int lda) {
    const int k = m < n ? m : n;
    int i, j, c;
    for (j = 0; j < k; j++) {
        double *v = a + (size_t)j * lda;
        double s = 0.0, alpha, beta, tau, scale;
        for (i = j + 1; i < m; i++) s += v[i] * v[i];
        if (s == 0.0) continue; /* column already triangular: H = I */
        alpha = v[j];
        beta = -copysign(sqrt(alpha * alpha + s), alpha);
        tau = (beta - alpha) / beta;
        scale = 1.0 / (alpha - beta);
        for (i = j + 1; i < m; i++) v[i] *= scale; /* v = [1; x / (alpha - beta)] */
        v[j] = beta;
        for (c = j + 1; c < n; c++) { /* a_c -= tau v (v^T a_c) */
            double *ac = a + (size_t)c * lda;
            double dot = ac[j];
            for (i = j + 1; i < m; i++) dot += v[i] * ac[i];
            dot *= tau;
            ac[j] -= dot;
            for (i = j + 1; i < m; i++) ac[i] -= dot * v[i];
        }
    }
}
