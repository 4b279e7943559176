/* Orthogonal-triangular decomposition in plain C (the algorithm of LAPACK's dgeqr2). */
#ifndef SSC_QR_H
#define SSC_QR_H

/* In-place Householder QR of the column-major m x n matrix a (leading dimension lda):
 * reflectors H = I - tau v v^T with v(0) = 1, beta = -sign(alpha) ||x|| (LAPACK's convention);
 * the upper triangle of the first min(m, n) rows becomes R, the reflectors are left below the
 * diagonal and tau discarded. Columns beyond the first min(m, n) are transformed too: for
 * [S | r] the last column becomes Q^T r. */
void ssc_householder(int m, int n, double *a, int lda);

#endif /* SSC_QR_H */
