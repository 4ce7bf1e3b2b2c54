"""Test shapes and independent references (quadrature) shared by the core tests."""

from __future__ import annotations

import numpy as np
from scipy.integrate import quad

from complex_deform.core.geometry import find_self_intersection, signed_area, winding_numbers


def blob(n: int, lobes: int = 5, depth: float = 0.3) -> np.ndarray:
    """A star-shaped, non-convex, counter-clockwise polygon with n vertices."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.exp(1j * t) * (1 + depth * np.cos(lobes * t))


def u_shape(n_per_side: int = 12) -> np.ndarray:
    """Two arms a thin gap apart (not star-shaped), counter-clockwise."""
    outline = [0, 3, 3 + 2j, 1.7 + 2j, 1.7 + 0.5j, 1.3 + 0.5j, 1.3 + 2j, 0 + 2j]
    pts = []
    for a, b in zip(outline, outline[1:] + outline[:1]):
        steps = max(2, int(n_per_side * abs(b - a) / 2))
        pts.extend(a + (b - a) * np.arange(steps) / steps)
    return np.array(pts)


def random_star(rng, n: int) -> np.ndarray:
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.3, 1.0, n)
    return radii * np.exp(1j * angles)


def random_bent(rng, n: int) -> np.ndarray:
    """A long noisy ellipse bent into a C: usually simple and not star-shaped."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 1 + 0.15 * rng.uniform(-1, 1, n)
    base = 2.5 * r * np.cos(t) + 0.35j * r * np.sin(t)
    bend = rng.uniform(1.7, 2.4)  # arc over pi: not star-shaped
    # Map the x axis to an arc of angle ~ 2*bend: a C shape (conformal, so simple stays simple).
    return 1j * np.exp(-1j * bend * base / 2.5) * 2.5 / bend


def random_simple_polygon(rng, n: int, star: bool) -> np.ndarray:
    while True:
        poly = random_star(rng, n) if star else random_bent(rng, n)
        edges = np.abs(np.roll(poly, -1) - poly)
        if edges.min() > 1e-3 and find_self_intersection(poly) is None:
            return poly if signed_area(poly) > 0 else poly[::-1].copy()


def interior_points(rng, poly: np.ndarray, count: int) -> np.ndarray:
    lo = np.array([poly.real.min(), poly.imag.min()])
    hi = np.array([poly.real.max(), poly.imag.max()])
    found = []
    while sum(len(f) for f in found) < count:
        xy = rng.uniform(lo, hi, (4 * count, 2))
        z = xy[:, 0] + 1j * xy[:, 1]
        found.append(z[winding_numbers(poly, z) == 1])
    return np.concatenate(found)[:count]


def inward_normal(poly: np.ndarray, edge: int) -> complex:
    """Unit normal of a counter-clockwise polygon's edge, pointing inside."""
    d = poly[(edge + 1) % poly.size] - poly[edge]
    return 1j * d / abs(d)


def _complex_quad(func, limit=400):
    re = quad(lambda t: func(t).real, 0, 1, epsabs=1e-13, epsrel=1e-12, limit=limit)[0]
    im = quad(lambda t: func(t).imag, 0, 1, epsabs=1e-13, epsrel=1e-12, limit=limit)[0]
    return re + 1j * im


def cauchy_integral(poly: np.ndarray, f: np.ndarray, z: complex, power: int = 1) -> complex:
    """(power-1)!/(2 pi i) * closed integral of f(w) / (w - z)^power dw for piecewise-linear f."""
    n = poly.size
    total = 0j
    for e in range(n):
        a, b = poly[e], poly[(e + 1) % n]
        fa, fb = f[e], f[(e + 1) % n]
        total += _complex_quad(
            lambda t: (fa + (fb - fa) * t) / (a + (b - a) * t - z) ** power * (b - a)
        )
    factorial = 1 if power <= 2 else 2
    return factorial * total / (2j * np.pi)


def green_third_identity(poly: np.ndarray, f: np.ndarray, eta: complex) -> complex:
    """Lipman's 2D Green coordinates applied to target polygon f, by quadrature.

    g(eta) = sum_i phi_i(eta) f_i + sum_j psi_j(eta) s_j n(t'_j), from Green's
    third identity u(eta) = closed integral of (u dG/dn - G du/dn) with
    G = log|xi - eta| / (2 pi) and n the outward normal: the vertex part is
    the double-layer integral of the piecewise-linear f, the normal part the
    single-layer integral of the deformed edge's normal scaled by
    s_j = |t'_j| / |t_j|.
    """
    n = poly.size
    total = 0j
    for e in range(n):
        a, b = poly[e], poly[(e + 1) % n]
        fa, fb = f[e], f[(e + 1) % n]
        length = abs(b - a)
        normal = -1j * (b - a) / length  # outward for counter-clockwise
        deformed_normal = -1j * (fb - fa) / length  # s_j * unit normal of t'_j

        def integrand(t):
            xi = a + (b - a) * t
            d = xi - eta
            dG_dn = ((np.conj(normal) * d).real) / (2 * np.pi * abs(d) ** 2)
            G = np.log(abs(d)) / (2 * np.pi)
            return ((fa + (fb - fa) * t) * dG_dn - G * deformed_normal) * length

        total += _complex_quad(integrand)
    return total
