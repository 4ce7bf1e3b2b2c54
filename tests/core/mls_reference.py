"""MLS in decimal arithmetic of ample precision: weighted least squares by its normal equations.

An independent formulation of Schaefer et al.'s fits (no centroids, no
weight normalisation, no QR): the affine map ``[x, y, 1] T`` and the
similarity ``a v + b`` minimising ``sum w_i |f(p_i) - q_i|^2`` with
``w_i = |p_i - v|^(-2 alpha)``, solved exactly enough that any weight range
and any conditioning the float code meets is far inside its precision.
"""

from decimal import Decimal, getcontext, localcontext


def _d(x):
    return Decimal(float(x))


def _solve(matrix, right):
    """Gaussian elimination with partial pivoting on a small dense system."""
    n = len(matrix)
    a = [row[:] + [r] for row, r in zip(matrix, right)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(a[r][col]))
        a[col], a[pivot] = a[pivot], a[col]
        for r in range(col + 1, n):
            factor = a[r][col] / a[col][col]
            for c in range(col, n + 1):
                a[r][c] -= factor * a[col][c]
    x = [Decimal(0)] * n
    for r in reversed(range(n)):
        x[r] = (a[r][n] - sum(a[r][c] * x[c] for c in range(r + 1, n))) / a[r][r]
    return x


def _weights(controls, v, alpha):
    """The weights, after raising the precision to hold their whole range twice over."""
    vx, vy = _d(v.real), _d(v.imag)
    squared = [(_d(p.real) - vx) ** 2 + (_d(p.imag) - vy) ** 2 for p in controls]
    spread = (max(squared) / min(squared)).log10() * _d(alpha)
    getcontext().prec = 60 + 3 * int(spread)
    return [s ** (-_d(alpha)) for s in squared]


def affine(controls, targets, v, alpha):
    """f(v) for affine MLS, as a complex float."""
    with localcontext() as ctx:
        ctx.prec = 60
        w = _weights(controls, v, alpha)
        rows = [[_d(p.real), _d(p.imag), Decimal(1)] for p in controls]
        normal = [[sum(wi * r[i] * r[j] for wi, r in zip(w, rows)) for j in range(3)] for i in range(3)]
        point = [_d(v.real), _d(v.imag), Decimal(1)]
        out = []
        for part in ("real", "imag"):
            values = [_d(getattr(q, part)) for q in targets]
            t = _solve(normal, [sum(wi * r[i] * qi for wi, r, qi in zip(w, rows, values)) for i in range(3)])
            out.append(float(sum(pi * ti for pi, ti in zip(point, t))))
    return complex(out[0], out[1])


def similarity(controls, targets, v, alpha):
    """f(v) = a v + b for similarity MLS (a, b complex), as a complex float."""
    with localcontext() as ctx:
        ctx.prec = 60
        w = _weights(controls, v, alpha)
        # Real unknowns (a_re, a_im, b_re, b_im): f(p) = (a_re x - a_im y + b_re, a_im x + a_re y + b_im).
        rows = []
        values = []
        for p, q in zip(controls, targets):
            x, y = _d(p.real), _d(p.imag)
            rows.append([x, -y, Decimal(1), Decimal(0)])
            values.append(_d(q.real))
            rows.append([y, x, Decimal(0), Decimal(1)])
            values.append(_d(q.imag))
        ww = [wi for wi in w for _ in range(2)]
        normal = [[sum(wi * r[i] * r[j] for wi, r in zip(ww, rows)) for j in range(4)] for i in range(4)]
        right = [sum(wi * r[i] * qi for wi, r, qi in zip(ww, rows, values)) for i in range(4)]
        a_re, a_im, b_re, b_im = _solve(normal, right)
        x, y = _d(v.real), _d(v.imag)
        return complex(float(a_re * x - a_im * y + b_re), float(a_im * x + a_re * y + b_im))
