/* SPDX-License-Identifier: Apache-2.0 */
/*
 * lu.c: the dense linear algebra of the integrators: LU with partial pivoting
 * and the block form of the iteration matrix W = I - h g J that RODAS4, the
 * Rosenbrock 2(3) pair and BDF's Newton iteration factor and solve.
 * No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>

/* LU factorisation with partial pivoting of the n x n row-major matrix A.
 * The diagonal of U is stored as its reciprocal: the solves then multiply
 * (one division per column here instead of one per row in every solve). */
int dl_lu_factor(int n, double *A, int *piv) {
  int i, j, k;
  for (k = 0; k < n; ++k) {
    int p = k;
    double amax = fabs(A[k * n + k]), r;
    for (i = k + 1; i < n; ++i)
      if (fabs(A[i * n + k]) > amax) {
        amax = fabs(A[i * n + k]);
        p = i;
      }
    if (!(amax > 0.0) || !isfinite(amax)) return DL_ERR_SINGULAR;
    piv[k] = p;
    if (p != k)
      for (j = 0; j < n; ++j) {
        double t = A[k * n + j];
        A[k * n + j] = A[p * n + j];
        A[p * n + j] = t;
      }
    r = 1.0 / A[k * n + k];
    for (i = k + 1; i < n; ++i) {
      double l = A[i * n + k] * r;
      A[i * n + k] = l;
      for (j = k + 1; j < n; ++j) A[i * n + j] -= l * A[k * n + j];
    }
    A[k * n + k] = r;
  }
  return DL_SUCCESS;
}

void dl_lu_solve(int n, const double *A, const int *piv, double *b) {
  int i, j;
  for (i = 0; i < n; ++i) {
    int p = piv[i];
    if (p != i) {
      double t = b[i];
      b[i] = b[p];
      b[p] = t;
    }
    for (j = 0; j < i; ++j) b[i] -= A[i * n + j] * b[j];
  }
  for (i = n - 1; i >= 0; --i) {
    for (j = i + 1; j < n; ++j) b[i] -= A[i * n + j] * b[j];
    b[i] *= A[i * n + i];
  }
}

/* The iteration matrix W = I - h g J in blocks: the model couples the node masses
 * among themselves, while the friction state z and the oil temperature T have only
 * their diagonal Jacobian entry (dl_model_eval fills no coupling terms for them).
 * W is then the leading nb x nb block (LU-factored, row-major with leading
 * dimension nb) and the reciprocals wd[i] of the diagonal entries i >= nb.  The
 * solve is exactly the full LU's: partial pivoting never picks a zero row and the
 * zero blocks add exact zeros.  dl_coupled_size() falls back to nb = n if a Jacobian
 * ever has an entry outside those blocks. */
int dl_coupled_size(int n, int N, const double *J) {
  int i, j;
  for (i = 0; i < n; ++i)
    for (j = (i < N ? N : 0); j < n; ++j)
      if (j != i && J[i * n + j] != 0.0) return n;
  return N;
}

int dl_w_factor(int n, int nb, double hg, const double *J, double *W, int *piv, double *wd) {
  int i, j;
  for (i = 0; i < nb; ++i)
    for (j = 0; j < nb; ++j) W[i * nb + j] = (i == j ? 1.0 : 0.0) - hg * J[i * n + j];
  for (i = nb; i < n; ++i) {
    double d = 1.0 - hg * J[i * n + i];
    if (!(fabs(d) > 0.0) || !isfinite(d)) return DL_ERR_SINGULAR;
    wd[i] = 1.0 / d;
  }
  return dl_lu_factor(nb, W, piv);
}

void dl_w_solve(int n, int nb, const double *W, const int *piv, const double *wd, double *b) {
  int i;
  dl_lu_solve(nb, W, piv, b);
  for (i = nb; i < n; ++i) b[i] *= wd[i];
}
