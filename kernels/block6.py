"""Dense 6x6 linear algebra in registers (``wp.spatial_matrix``, ``wp.spatial_vector``) for the water's implicit
drag and the direct hinge solve.

Every loop has constant bounds, so Warp unrolls it and the compiler drops the branches on the indices: a Cholesky
factor in half the time of loops bounded by an index, a product in a fifth of the built-in 6x6 product's (measured
on the CPU, docs/design/throughput.md). Each function fixes its operations' order, so results are reproducible.
"""

import warp as wp


@wp.func
def cholesky6(K: wp.spatial_matrix):
    """The lower Cholesky factor of a symmetric positive definite 6x6 ``K`` (its lower triangle read; a pivot
    clamped at 1e-30)."""
    L = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            if j <= i:
                s = K[i, j]
                for k in range(6):
                    if k < j:
                        s = s - L[i, k] * L[j, k]
                if i == j:
                    L[i, i] = wp.sqrt(wp.max(s, 1.0e-30))
                else:
                    L[i, j] = s / L[j, j]
    return L


@wp.func
def cho_solve6(L: wp.spatial_matrix, b: wp.spatial_vector):
    """``K^-1 b`` from ``K``'s Cholesky factor ``L``."""
    y = wp.spatial_vector()
    for i in range(6):
        s = b[i]
        for k in range(6):
            if k < i:
                s = s - L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = wp.spatial_vector()
    for ii in range(6):
        i = 5 - ii
        s = y[i]
        for k in range(6):
            if k > i:
                s = s - L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@wp.func
def lower_inverse6(L: wp.spatial_matrix):
    """The inverse of a lower triangular 6x6 ``L`` with a nonzero diagonal (lower triangular too)."""
    X = wp.spatial_matrix()
    for j in range(6):
        X[j, j] = 1.0 / L[j, j]
        for i in range(6):
            if i > j:
                s = float(0.0)
                for k in range(6):
                    if k >= j and k < i:
                        s = s + L[i, k] * X[k, j]
                X[i, j] = -s / L[i, i]
    return X


@wp.func
def mul6(A: wp.spatial_matrix, B: wp.spatial_matrix):
    """``A B``."""
    C = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            s = float(0.0)
            for k in range(6):
                s = s + A[i, k] * B[k, j]
            C[i, j] = s
    return C


@wp.func
def mul6_nt(A: wp.spatial_matrix, B: wp.spatial_matrix):
    """``A B^T``."""
    C = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            s = float(0.0)
            for k in range(6):
                s = s + A[i, k] * B[j, k]
            C[i, j] = s
    return C


@wp.func
def spd_inverse6(K: wp.spatial_matrix):
    """The inverse of a symmetric positive definite 6x6 ``K`` (its lower triangle read; a pivot clamped at 1e-30),
    symmetric as rounded, from ``K = L D L^T`` (``L`` unit lower): ``K^-1 = X^T D^-1 X`` with ``X = L^-1``. No
    square roots and one division a column: a shorter chain of dependent operations than a Cholesky factor and its
    inverse (each column's square root and divisions wait on the last column's)."""
    L = wp.spatial_matrix()  # below the diagonal: L; on it: 1 / D
    E = wp.spatial_matrix()  # E[i, k] = L[i, k] D[k]
    for j in range(6):
        d = K[j, j]
        for k in range(6):
            if k < j:
                d = d - L[j, k] * E[j, k]
        r = 1.0 / wp.max(d, 1.0e-30)
        L[j, j] = r
        for i in range(6):
            if i > j:
                e = K[i, j]
                for k in range(6):
                    if k < j:
                        e = e - L[i, k] * E[j, k]
                E[i, j] = e
                L[i, j] = e * r
    X = wp.spatial_matrix()  # L^-1, unit lower
    for j in range(6):
        X[j, j] = 1.0
        for i in range(6):
            if i > j:
                x = -L[i, j]
                for k in range(6):
                    if k > j and k < i:
                        x = x - L[i, k] * X[k, j]
                X[i, j] = x
    C = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            if j <= i:
                c = float(0.0)
                for k in range(6):
                    if k >= i:
                        c = c + X[k, i] * (L[k, k] * X[k, j])
                C[i, j] = c
                C[j, i] = c
    return C


@wp.func
def mul6_nt_lower(A: wp.spatial_matrix, L: wp.spatial_matrix):
    """``A L^T`` for a lower triangular ``L``: :func:`mul6_nt` without the terms of ``L``'s zeros (the same
    result: they add exact zeros)."""
    C = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            s = float(0.0)
            for k in range(6):
                if k <= j:
                    s = s + A[i, k] * L[j, k]
            C[i, j] = s
    return C


@wp.func
def mul6_nt_tril(A: wp.spatial_matrix, B: wp.spatial_matrix):
    """The lower triangle of ``A B^T`` (the upper one zero): what a symmetric product needs for a Cholesky
    factor, which reads the lower triangle alone."""
    C = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            if j <= i:
                s = float(0.0)
                for k in range(6):
                    s = s + A[i, k] * B[j, k]
                C[i, j] = s
    return C


@wp.func
def matvec6_lower(L: wp.spatial_matrix, x: wp.spatial_vector):
    """``L x`` for a lower triangular ``L`` (its zeros' terms left out: the same result)."""
    y = wp.spatial_vector()
    for i in range(6):
        s = float(0.0)
        for k in range(6):
            if k <= i:
                s = s + L[i, k] * x[k]
        y[i] = s
    return y


@wp.func
def matvec6_t_lower(L: wp.spatial_matrix, x: wp.spatial_vector):
    """``L^T x`` for a lower triangular ``L`` (its zeros' terms left out: the same result)."""
    y = wp.spatial_vector()
    for i in range(6):
        s = float(0.0)
        for k in range(6):
            if k >= i:
                s = s + L[k, i] * x[k]
        y[i] = s
    return y


@wp.func
def matvec6(A: wp.spatial_matrix, x: wp.spatial_vector):
    """``A x``."""
    y = wp.spatial_vector()
    for i in range(6):
        s = float(0.0)
        for k in range(6):
            s = s + A[i, k] * x[k]
        y[i] = s
    return y


@wp.func
def matvec6_t(A: wp.spatial_matrix, x: wp.spatial_vector):
    """``A^T x``."""
    y = wp.spatial_vector()
    for i in range(6):
        s = float(0.0)
        for k in range(6):
            s = s + A[k, i] * x[k]
        y[i] = s
    return y


@wp.func
def rotated_sym6(R: wp.mat33, A: wp.spatial_matrix):
    """``R6 A R6^T`` for a symmetric ``A`` and ``R6 = diag(R, R)`` (a body-frame 6x6 in the world frame), symmetric
    as rounded. Plain multiplies and adds: Warp's ``mat33 * mat33`` sums with ``fmaf``, a library call on a CPU
    target without FMA instructions, and took twice as long (docs/design/throughput.md, "0.7.0")."""
    T = wp.spatial_matrix()  # A R6^T
    for i in range(6):
        for j in range(6):
            s = float(0.0)
            for k in range(3):
                if j < 3:
                    s = s + A[i, k] * R[j, k]
                else:
                    s = s + A[i, k + 3] * R[j - 3, k]
            T[i, j] = s
    C = wp.spatial_matrix()
    for i in range(6):
        for j in range(6):
            if j <= i:
                s = float(0.0)
                for k in range(3):
                    if i < 3:
                        s = s + R[i, k] * T[k, j]
                    else:
                        s = s + R[i - 3, k] * T[k + 3, j]
                C[i, j] = s
                C[j, i] = s
    return C


@wp.func
def blocks6(A: wp.spatial_matrix):
    """The 3x3 blocks of ``A = [[A11, A12], [A21, A22]]``."""
    A11 = wp.mat33()
    A12 = wp.mat33()
    A21 = wp.mat33()
    A22 = wp.mat33()
    for i in range(3):
        for j in range(3):
            A11[i, j] = A[i, j]
            A12[i, j] = A[i, j + 3]
            A21[i, j] = A[i + 3, j]
            A22[i, j] = A[i + 3, j + 3]
    return A11, A12, A21, A22


@wp.func
def from_blocks6(A11: wp.mat33, A12: wp.mat33, A21: wp.mat33, A22: wp.mat33):
    """The 6x6 ``[[A11, A12], [A21, A22]]``."""
    A = wp.spatial_matrix()
    for i in range(3):
        for j in range(3):
            A[i, j] = A11[i, j]
            A[i, j + 3] = A12[i, j]
            A[i + 3, j] = A21[i, j]
            A[i + 3, j + 3] = A22[i, j]
    return A
