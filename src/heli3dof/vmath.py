"""Vectorisable sin, cos and tanh: no libm call, branch-free cores, for loops over lanes.

numba's pip builds have no vector libm, so a loop that calls ``math.sin`` does not vectorise.
The cores here are plain arithmetic and selects, so LLVM turns a loop over lanes into SIMD:

- ``sincos_core(x)``: Cody-Waite reduction by π/2 (x = k π/2 + r, |r| ≲ π/4; π/2 split in
  three 33-bit parts, so k·part is exact for |k| < 2^20), then fdlibm's minimax kernels for
  sin r and cos r and a select on the quadrant k mod 4. Valid for |x| ≤ ``SINCOS_MAX``
  (2^19 π/2 ≈ 8.2e5 rad); outside it the result is meaningless, so a caller that uses the core
  directly must check ``abs(x) <= SINCOS_MAX`` (the lane kernel counts such arguments and
  redoes the step with the guarded functions).
- ``sin``, ``cos``, ``sincos``: the guarded forms, the core inside ``SINCOS_MAX`` and
  ``math.sin`` / ``math.cos`` outside (NaN for ±inf and NaN), so no argument ever gives a
  silently wrong value.
- ``tanh``: tanh |x| = m/(m + 2) with m = e^{2|x|} − 1 (``expm1_core``: Cody-Waite reduction
  by ln 2, a degree-13 Taylor polynomial of e^r − 1 on |r| ≤ ln2/2, the power of two built
  by selects), |x| clamped at 22 where tanh is 1 in double precision; branch-free, NaN in
  gives NaN out.
- ``atan``: fdlibm's ``atan`` with its branches turned into selects; every x.

Accuracy (``tests/test_vmath.py``, dense grid and random points against ``math``): within
2 ulp or 1e-15 absolute over the whole valid range.
"""

from __future__ import annotations

import math

from .jit import inline_njit

#: |x| up to which ``sincos_core`` is valid [rad].
SINCOS_MAX = 2.0**19 * (0.5 * math.pi)

_TWO_OVER_PI = 6.36619772367581382433e-01
# π/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 (fdlibm's 33 + 33 + 53 bit split)
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
# 1.5 · 2^52: adding and subtracting it rounds a double of magnitude < 2^51 to an integer.
_ROUND = 6755399441055744.0

# fdlibm __kernel_sin / __kernel_cos minimax coefficients on [-π/4, π/4].
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@inline_njit
def sincos_core(x):
    """(sin x, cos x) for |x| ≤ SINCOS_MAX, branch-free (see the module docstring)."""
    k = (x * _TWO_OVER_PI + _ROUND) - _ROUND
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    s = r + (z * r) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    pc = z * (z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    c = w + (((1.0 - w) - hz) + pc)
    q = k - 4.0 * ((0.25 * k + _ROUND) - _ROUND)  # k mod 4 in {-2, -1, 0, 1, 2}, exact
    sin_x = s if q == 0.0 else (c if q == 1.0 else (-c if q == -1.0 else -s))
    cos_x = c if q == 0.0 else (-s if q == 1.0 else (s if q == -1.0 else -c))
    return sin_x, cos_x


@inline_njit
def sincos(x):
    """(sin x, cos x): ``sincos_core`` inside SINCOS_MAX, ``math`` outside (NaN if not finite)."""
    if abs(x) <= SINCOS_MAX:
        return sincos_core(x)
    if not math.isfinite(x):
        return math.nan, math.nan
    return math.sin(x), math.cos(x)


@inline_njit
def sin(x):
    """sin x (guarded: ``sincos``)."""
    return sincos(x)[0]


@inline_njit
def cos(x):
    """cos x (guarded: ``sincos``)."""
    return sincos(x)[1]


_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
# 1/k! for k = 2..13: the Taylor coefficients of e^r − 1 after r.
_E = tuple(1.0 / math.factorial(k) for k in range(2, 14))


@inline_njit
def expm1_core(y):
    """e^y − 1 for 0 ≤ y ≤ 44, branch-free (see the module docstring)."""
    n = (y * _INV_LN2 + _ROUND) - _ROUND
    r = (y - n * _LN2_HI) - n * _LN2_LO
    p = _E[11]
    for i in range(10, -1, -1):
        p = _E[i] + r * p
    p = r + r * (r * p)
    t, m = 1.0, n  # t = 2^n, n < 64, by its binary digits
    for bit in (32.0, 16.0, 8.0, 4.0, 2.0, 1.0):
        on = m >= bit
        t = t * (2.0**bit) if on else t
        m = m - bit if on else m
    return t * p + (t - 1.0)


@inline_njit
def tanh(x):
    """tanh x, branch-free and valid for every x (see the module docstring)."""
    a = abs(x)
    m = expm1_core(2.0 * (22.0 if a > 22.0 else a))  # a select: numba's min is a call
    return math.copysign(m / (m + 2.0), x) if x == x else x


# fdlibm s_atan.c: atan of the breakpoints 0.5, 1, 1.5, inf (high and low parts) and the
# odd minimax polynomial on |x| < 7/16.
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
            9.82793723247329054082e-01, 1.57079632679489655800e00)  # fmt: skip
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
            1.39033110312309984516e-17, 6.12323399573676603587e-17)  # fmt: skip
_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)  # fmt: skip


@inline_njit
def atan(x):
    """atan x for every x, branch-free: fdlibm's reduction to |t| < 7/16 by the breakpoints
    7/16, 11/16, 19/16, 39/16 (chosen by selects), its minimax polynomial and the breakpoint's
    atan in two parts; NaN in gives NaN out."""
    a = abs(x)
    # breakpoint b: t = (a − b)/(1 + b a), or t = −1/a beyond 39/16
    i = 0.0 if a < 0.6875 else (1.0 if a < 1.1875 else (2.0 if a < 2.4375 else 3.0))
    num = 2.0 * a - 1.0 if i == 0.0 else (a - 1.0 if i == 1.0 else (a - 1.5 if i == 2.0 else -1.0))
    den = 2.0 + a if i == 0.0 else (a + 1.0 if i == 1.0 else (1.0 + 1.5 * a if i == 2.0 else a))
    small = a < 0.4375
    t = a if small else num / den
    z = t * t
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8] + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    hi = _ATAN_HI[0] if i == 0.0 else (_ATAN_HI[1] if i == 1.0 else
                                       (_ATAN_HI[2] if i == 2.0 else _ATAN_HI[3]))  # fmt: skip
    lo = _ATAN_LO[0] if i == 0.0 else (_ATAN_LO[1] if i == 1.0 else
                                       (_ATAN_LO[2] if i == 2.0 else _ATAN_LO[3]))  # fmt: skip
    r = t - t * (s1 + s2) if small else hi - ((t * (s1 + s2) - lo) - t)
    return math.copysign(r, x) if x == x else x
