"""Transcendentals, Gaussian filters and small dot products that give the same bytes on every CPU.

numpy picks its ``exp``, ``expm1``, ``log``, ``power``, ``tanh``, ``arctan2``... kernels by
the CPU it runs on (AVX-512 SVML-style, AVX2/FMA3, or the C library's scalar code), and they
differ in the last bits: a texture made on an AVX-512 machine then differs from one made on an
AVX2 machine (issue 21). scipy's Gaussian filters weigh their taps with numpy's ``exp``, and
``@`` on small vectors goes to OpenBLAS, whose kernels are per CPU too.

Here every function is built from IEEE-754 operations numpy rounds the same way everywhere
(``+ - * /``, ``sqrt``, ``rint``, ``floor``, ``frexp``, ``ldexp``), applied elementwise in a fixed
order: no reduction whose order depends on the SIMD width, no fused multiply-add. float64 in,
float64 out. Accuracy (checked against numpy in ``tests/test_cpu_identity.py``): ``exp``,
``expm1``, ``log``, ``tanh`` within 4 ULP, ``arctan2`` within 8 ULP; ``power`` is
``exp(y log x)`` (relative error about ``|y log x|`` ULP, far below float32 resolution).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

# ln 2 split so that k * _LN2_HI is exact for |k| < 2^11 (fdlibm's constants)
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
#: 1/n! for n = 0..17 (Horner coefficients of exp and expm1 on |r| <= ln2 / 2)
_INV_FACTORIAL = tuple(1.0 / math.factorial(n) for n in range(18))
#: where expm1 switches from its series to exp(x) - 1
_EXPM1_SERIES = 0.35
#: 2 / (2k + 1) for k = 1..11 (series of log((1 + s) / (1 - s)) / s - 2)
_LOG_SERIES = tuple(2.0 / (2 * k + 1) for k in range(1, 12))
_SQRT_HALF = math.sqrt(0.5)
_LN2 = math.log(2.0)


def _horner(x: np.ndarray, coefficients) -> np.ndarray:
    """``c0 + x (c1 + x (c2 + ...))``, highest term first."""
    acc = np.full_like(x, coefficients[-1])
    for c in reversed(coefficients[:-1]):
        acc *= x
        acc += c
    return acc


def exp(x) -> np.ndarray:
    """``e**x``: ``2**k exp(r)``, ``|r| <= ln2 / 2``, ``exp(r)`` by its Taylor series."""
    x = np.asarray(x, dtype=np.float64)
    nan = np.isnan(x)
    x = np.clip(np.where(nan, 0.0, x), -746.0, 710.0)
    k = np.rint(x * _INV_LN2)
    r = (x - k * _LN2_HI) - k * _LN2_LO
    with np.errstate(over="ignore"):
        out = np.ldexp(_horner(r, _INV_FACTORIAL[:14]), k.astype(np.int32))
    return np.where(nan, np.nan, out)


def expm1(x) -> np.ndarray:
    """``e**x - 1``, accurate near 0 (series there, :func:`exp` minus one elsewhere)."""
    x = np.asarray(x, dtype=np.float64)
    small = np.abs(x) < _EXPM1_SERIES
    series = x * _horner(np.where(small, x, 0.0), _INV_FACTORIAL[1:18])
    with np.errstate(invalid="ignore"):
        return np.where(small, series, exp(np.where(small, 0.0, x)) - 1.0)


def log(x) -> np.ndarray:
    """Natural log: ``x = m 2**e``, ``m`` in [sqrt(1/2), sqrt(2)), ``log m`` by the series of
    ``2 atanh(s)``, ``s = (m - 1) / (m + 1)``. 0 gives -inf, negatives NaN, inf inf."""
    x = np.asarray(x, dtype=np.float64)
    usable = np.isfinite(x) & (x > 0)
    m, e = np.frexp(np.where(usable, x, 1.0))
    low = m < _SQRT_HALF
    m = np.where(low, 2.0 * m, m)
    e = (e - low).astype(np.float64)
    f = m - 1.0
    s = f / (2.0 + f)
    s2 = s * s
    log_m = 2.0 * s + s * (s2 * _horner(s2, _LOG_SERIES))
    out = e * _LN2_HI + (log_m + e * _LN2_LO)
    special = np.where(x == 0, -np.inf, np.where(x == np.inf, np.inf, np.nan))
    return np.where(usable, out, special)


def log2(x) -> np.ndarray:
    """Base-2 log (:func:`log` over ln 2)."""
    return log(x) / _LN2


def power(x, y) -> np.ndarray:
    """``x**y`` for ``x >= 0`` as ``exp(y log x)`` (``x**0 = 1``; 0 to a positive power 0)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.where(y == 0, 1.0, exp(y * log(x)))


def tanh(x) -> np.ndarray:
    """Hyperbolic tangent through :func:`expm1` (no cancellation near 0)."""
    x = np.asarray(x, dtype=np.float64)
    t = expm1(-2.0 * np.abs(x))
    return np.copysign(-t / (2.0 + t), x)


def _arctan_unit(z: np.ndarray) -> np.ndarray:
    """``atan z`` for z in [0, 1]: two half-angle steps to [0, tan(pi/16)], then its series."""
    for _ in range(2):
        z = z / (1.0 + np.sqrt(1.0 + z * z))
    z2 = z * z
    series = _horner(-z2, tuple(1.0 / (2 * k + 1) for k in range(14)))
    return 4.0 * (z * series)


def arctan2(y, x) -> np.ndarray:
    """Angle of ``(x, y)`` in [-pi, pi] (finite inputs; (0, 0) gives 0)."""
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    ay, ax = np.abs(y), np.abs(x)
    big, small = np.maximum(ay, ax), np.minimum(ay, ax)
    z = np.divide(small, big, out=np.zeros_like(big), where=big > 0)
    a = _arctan_unit(z)
    a = np.where(ay > ax, 0.5 * math.pi - a, a)
    a = np.where(x < 0, math.pi - a, a)
    return np.copysign(a, y)


def gaussian_kernel(sigma: float, radius: int) -> np.ndarray:
    """(2 radius + 1,) normalised Gaussian taps (as scipy.ndimage builds them, with :func:`exp`
    and a correctly rounded sum)."""
    taps = np.arange(-radius, radius + 1, dtype=np.float64)
    phi = exp(-0.5 / (float(sigma) * float(sigma)) * (taps * taps))
    return phi / math.fsum(phi.tolist())


def gaussian_filter1d(values, sigma: float, axis: int = -1, *, mode="reflect", cval=0.0,
                      truncate=4.0) -> np.ndarray:  # fmt: skip
    """``scipy.ndimage.gaussian_filter1d`` (order 0) with :func:`gaussian_kernel`'s taps."""
    radius = int(float(truncate) * float(sigma) + 0.5)
    weights = gaussian_kernel(sigma, radius)
    return ndimage.correlate1d(values, weights, axis=axis, mode=mode, cval=cval)


def gaussian_filter(values, sigma: float, *, mode="reflect", cval=0.0, truncate=4.0):
    """``scipy.ndimage.gaussian_filter`` (one ``sigma``, order 0): :func:`gaussian_filter1d`
    along every axis in turn, in the input's dtype."""
    out = np.asarray(values)
    if not float(sigma) > 1e-15:
        return out.copy()
    for axis in range(out.ndim):
        out = gaussian_filter1d(out, sigma, axis, mode=mode, cval=cval, truncate=truncate)
    return out


def dot3(points, vector) -> np.ndarray:
    """``points @ vector`` for (..., 3) points and a (3,) vector, summed x + y + z (no BLAS)."""
    p = np.asarray(points)
    v = np.asarray(vector)
    return p[..., 0] * v[0] + p[..., 1] * v[1] + p[..., 2] * v[2]


def integer_power(base: float, exponent: int) -> float:
    """``base**exponent`` for an integer ``exponent >= 0`` by repeated multiplication (the C
    library's ``pow`` has per-CPU variants)."""
    out = 1.0
    for _ in range(int(exponent)):
        out *= float(base)
    return out


def matmul3(points, matrix) -> np.ndarray:
    """``points @ matrix`` for (..., 3) points and a (3, k) matrix, summed over the rows in order
    (no BLAS)."""
    p = np.asarray(points)
    m = np.asarray(matrix)
    return p[..., 0:1] * m[0] + p[..., 1:2] * m[1] + p[..., 2:3] * m[2]


def hypot(a, b) -> np.ndarray:
    """``sqrt(a a + b b)`` (lengths in metres: no overflow to guard against)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return np.sqrt(a * a + b * b)


def gram3(rows: np.ndarray) -> np.ndarray:
    """(3, 3) ``rows.T @ rows`` of (k, 3) float64 rows, each entry one numpy sum (no BLAS)."""
    rows = np.asarray(rows, dtype=np.float64)
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(i, 3):
            out[i, j] = out[j, i] = float(np.sum(rows[:, i] * rows[:, j]))
    return out


def principal_axis(matrix: np.ndarray) -> np.ndarray:
    """(3,) unit eigenvector of the largest eigenvalue of a symmetric (3, 3) matrix (sign
    arbitrary): cyclic Jacobi rotations in Python floats (LAPACK's ``eigh`` rounds by the CPU's
    BLAS kernels)."""
    a = [[float(v) for v in row] for row in np.asarray(matrix, dtype=np.float64)]
    v = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    for _ in range(32):
        off = abs(a[0][1]) + abs(a[0][2]) + abs(a[1][2])
        if off <= 1e-300 + 1e-18 * (abs(a[0][0]) + abs(a[1][1]) + abs(a[2][2])):
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if a[p][q] == 0.0:
                continue
            theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q])
            t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):  # A <- A J (columns p, q)
                akp, akq = a[k][p], a[k][q]
                a[k][p], a[k][q] = c * akp - s * akq, s * akp + c * akq
            for k in range(3):  # A <- J^T A (rows p, q)
                apk, aqk = a[p][k], a[q][k]
                a[p][k], a[q][k] = c * apk - s * aqk, s * apk + c * aqk
            for k in range(3):
                vkp, vkq = v[k][p], v[k][q]
                v[k][p], v[k][q] = c * vkp - s * vkq, s * vkp + c * vkq
    best = max(range(3), key=lambda i: (a[i][i], -i))
    axis = np.array([v[0][best], v[1][best], v[2][best]])
    return axis / math.sqrt(float(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2))


def solve3(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(3,) solution of a (3, 3) linear system by Cramer's rule (NaN when singular)."""
    m = np.asarray(matrix, dtype=np.float64)

    def det(x):
        return (
            x[0, 0] * (x[1, 1] * x[2, 2] - x[1, 2] * x[2, 1])
            - x[0, 1] * (x[1, 0] * x[2, 2] - x[1, 2] * x[2, 0])
            + x[0, 2] * (x[1, 0] * x[2, 1] - x[1, 1] * x[2, 0])
        )

    whole = det(m)
    out = np.empty(3)
    for k in range(3):
        replaced = m.copy()
        replaced[:, k] = rhs
        out[k] = det(replaced) / whole if whole != 0 else np.nan
    return out


def inverse3(matrix: np.ndarray) -> np.ndarray:
    """Inverse of a (3, 3) matrix by its adjugate (LAPACK's ``inv`` rounds by the CPU's BLAS);
    raises ``np.linalg.LinAlgError`` when singular."""
    m = np.asarray(matrix, dtype=np.float64)
    cofactor = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            r = [k for k in range(3) if k != i]
            c = [k for k in range(3) if k != j]
            minor = m[r[0], c[0]] * m[r[1], c[1]] - m[r[0], c[1]] * m[r[1], c[0]]
            cofactor[i, j] = minor if (i + j) % 2 == 0 else -minor
    det = m[0, 0] * cofactor[0, 0] + m[0, 1] * cofactor[0, 1] + m[0, 2] * cofactor[0, 2]
    if det == 0 or not np.isfinite(det):
        raise np.linalg.LinAlgError("singular matrix")
    return cofactor.T / det
