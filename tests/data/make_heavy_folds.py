#!/usr/bin/env python3
"""Folds of a heavier, stiffer vehicle than the paper's, made independently of qcar.

Standard library only. The model is that of docs/model.md (smooth tyre contact). A fold of
the period-1 response in f is a solution (y, f) of the extended system

    P(y; f) - y = 0,     det(DP(y; f) - I) = 0,

with P the stroboscopic map (one forcing period) and DP its monodromy. P and DP are
integrated together by classical RK4 with N steps per period; Newton's method solves the
five equations in (y, ln f), its Jacobian by central differences of the residual. Each fold
is solved at N and 2N and extrapolated to h -> 0 (Richardson, fourth order): the value
written. The extrapolation's change is its error estimate (the fold at 2N minus the value).

This differs from qcar's method in each part that matters: no continuation and no test
function (the determinant itself is the fold equation), finite-difference Newton, and the
continuous-time limit instead of one step count. The starting guesses (state and frequency
near each fold) were read off a qcar branch; Newton finds the fold from them on its own.

Run: python3 make_heavy_folds.py > heavy_folds_phi0_0.3.csv (a few minutes).
"""

import math
import sys

M, m = 300.0, 40.0
KS, BS, ES = 2e4, 1500.0, 2e5
KT, BT, ET = 2e5, 100.0, 1e6
PHI0 = 0.3

# (label, start state x1, v1, x2, v2, start f Hz, steps per period N)
STARTS = [
    ("body", (-8.66345068182454, 208.0218233728576, -3.6446163033056314, 233.05387652557377),
     15.626988354988239, 6000),
    ("low", (-0.25233004228174344, -4.6434274247291185, -0.09284431447356689, 5.320703257152286),
     2.6583045805478007, 3000),
    ("wheel", (0.009630348276926014, -0.700260336836755, -0.17196361292766846, -36.50878657908424),
     23.35142331514574, 3000),
]


def rhs(t, y, phi, w, phase_w):
    """State derivative and the Jacobian's entries (Ks, Kt) at time t."""
    x1, v1, x2, v2 = y
    s, c = math.sin(phase_w * t), math.cos(phase_w * t)
    p, pd = phi * s, phi * w * c
    d = x1 - x2
    e = x2 - p
    fs = KS * d + ES * d ** 3 + BS * (v1 - v2)
    ft = KT * e + ET * e ** 3 + BT * (v2 - pd)
    ks = KS + 3.0 * ES * d * d
    kt = KT + 3.0 * ET * e * e
    return (v1, -fs / M, v2, (fs - ft) / m), ks, kt


def deriv(t, z, f):
    """Derivative of z = (y, Phi) (4 + 16 numbers, Phi row-major)."""
    w = 2.0 * math.pi * f
    dy, ks, kt = rhs(t, z[:4], PHI0, w, w)
    jac = (
        (0.0, 1.0, 0.0, 0.0),
        (-ks / M, -BS / M, ks / M, BS / M),
        (0.0, 0.0, 0.0, 1.0),
        (ks / m, BS / m, -(ks + kt) / m, -(BS + BT) / m),
    )
    ph = z[4:]
    out = list(dy)
    for i in range(4):
        ji = jac[i]
        for j in range(4):
            out.append(ji[0] * ph[j] + ji[1] * ph[4 + j] + ji[2] * ph[8 + j] + ji[3] * ph[12 + j])
    return out


def period_map(y, f, n):
    """P(y) and DP after one forcing period by RK4 with n steps."""
    h = 1.0 / (f * n)
    z = list(y) + [1.0 if i == j else 0.0 for i in range(4) for j in range(4)]
    for k in range(n):
        t = k * h
        k1 = deriv(t, z, f)
        k2 = deriv(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(z, k1)], f)
        k3 = deriv(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(z, k2)], f)
        k4 = deriv(t + h, [a + h * b for a, b in zip(z, k3)], f)
        z = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(z, k1, k2, k3, k4)]
    return z[:4], [z[4 + 4 * i: 8 + 4 * i] for i in range(4)]


def det(a):
    a = [row[:] for row in a]
    n = len(a)
    d = 1.0
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        if a[p][c] == 0.0:
            return 0.0
        if p != c:
            a[c], a[p] = a[p], a[c]
            d = -d
        d *= a[c][c]
        for r in range(c + 1, n):
            q = a[r][c] / a[c][c]
            for k in range(c, n):
                a[r][k] -= q * a[c][k]
    return d


def solve(a, b):
    n = len(b)
    a = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        for r in range(n):
            if r != c:
                q = a[r][c] / a[c][c]
                for k in range(c, n + 1):
                    a[r][k] -= q * a[c][k]
    return [a[i][n] / a[i][i] for i in range(n)]


def residual(u, n, scale):
    """[P(y) - y] / scale and det(DP - I), u = (y, ln f)."""
    y, f = u[:4], math.exp(u[4])
    py, dp = period_map(y, f, n)
    g = [(py[i] - y[i]) / scale[i] for i in range(4)]
    return g + [det([[dp[i][j] - (1.0 if i == j else 0.0) for j in range(4)] for i in range(4)])]


def fold(y0, f0, n):
    scale = [max(abs(v), 1e-3) for v in y0]
    u = list(y0) + [math.log(f0)]
    for _ in range(30):
        r = residual(u, n, scale)
        steps = [1e-6 * scale[i] for i in range(4)] + [1e-7]
        cols = []
        for k in range(5):
            up, dn = u[:], u[:]
            up[k] += steps[k]
            dn[k] -= steps[k]
            ru, rd = residual(up, n, scale), residual(dn, n, scale)
            cols.append([(a - b) / (2.0 * steps[k]) for a, b in zip(ru, rd)])
        jac = [[cols[k][i] for k in range(5)] for i in range(5)]
        du = solve(jac, [-v for v in r])
        u = [a + b for a, b in zip(u, du)]
        if abs(du[4]) < 1e-13 and max(abs(du[i]) / scale[i] for i in range(4)) < 1e-11:
            break
    return math.exp(u[4]), u[:4]


def main():
    print("label,phi0_m,f_fold_hz,error_hz,f_at_n_hz,f_at_2n_hz,n")
    for label, y0, f0, n in STARTS:
        f1, y1 = fold(y0, f0, n)
        f2, _ = fold(y1, f1, 2 * n)
        value = f2 + (f2 - f1) / 15.0
        print(f"{label},{PHI0},{value:.12f},{abs(value - f2):.3e},{f1:.12f},{f2:.12f},{n}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
