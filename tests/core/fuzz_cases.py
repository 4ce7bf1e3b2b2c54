"""A seeded generator of random simple polygons and query points, and the invariants every
method must keep on them (issue 8).  Shared by ``test_fuzz.py`` (a few hundred cases) and
``tools/fuzz.py`` (thousands, with a summary table).

Cages are simple by construction (star-shaped, convex, a conformal image of an
ellipse, a thick spiral, a comb) and then certified simple independently of the
code under test: every pair of non-adjacent edges is farther apart than float
rounding could hide, and no vertex turns back.  Query points are inside by the
same kind of certificate, or on the boundary by construction.
"""

from __future__ import annotations

import zlib

import numpy as np

from complex_deform.core import InputError, bind

KINDS = ("star", "smooth_star", "convex", "c_shape", "spiral", "comb")
CAGE_METHODS = ("cauchy_green", "szego")
# Relative tolerances of item 2: complex128 and complex64 storage.
TOLERANCE = {np.complex128: 1e-9, np.complex64: 1e-5}
# The covariance variant binds rounded numbers (rotation * cage + shift), so its exact answer is the
# base problem's with the cage and points moved by rounding errors; where the problem is that sensitive
# (a point 1e-9 from the edge of a thin cage, Szegő's fit on a fine comb) no method can do better.  A
# covariance error above the tolerance is therefore accepted up to SENSITIVITY_FACTOR times the spread
# of two binds of the base problem with its inputs moved by random errors of that size (the rounding
# met is one direction among many: it can be several times worse than a random one), never above
# SENSITIVITY_CAP times the flat tolerance (1e-6 of the size in complex128, a tenth of what float32
# storage allows; P2P's tolerance is already scaled by its coefficients' amplification).  For the least
# squares methods (Szegő, P2P) what a backward-stable solve can reach, eps times the condition number
# of the fit built from the public coordinates, is allowed too, uncapped: the method under test
# cannot inflate it (Szegő's fit on a thin 242-point comb has condition number 7.8e9).  The flat
# tolerance's verdict is kept as a report-only row.
SENSITIVITY_FACTOR = 10.0
SENSITIVITY_CAP = 1000.0
REPORT_ONLY = " (report only)"
# Controls whose spread across their best line is below this share of the spread along it are degenerate
# for an affine fit (a refusal is then right; the method refuses from about 1e-6).
DEGENERATE_SPREAD = 1e-5


# --- polygons ---------------------------------------------------------------------------

def _star(rng, n):
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    angles += np.arange(n) * 1e-3  # no two equal angles
    return rng.uniform(0.3, 1.0, n) * np.exp(1j * angles)


def _smooth_star(rng, n):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 1 + 0.3 * np.cos(rng.integers(2, 7) * t + rng.uniform(0, 6)) + 0.1 * np.sin(3 * t)
    return r * np.exp(1j * t)


def _convex(rng, n):
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    return np.cos(t) + 1j * rng.uniform(0.2, 1.0) * np.sin(t)


def _c_shape(rng, n):
    t = np.linspace(0, 2 * np.pi, max(n, 8), endpoint=False)
    r = 1 + 0.1 * rng.uniform(-1, 1, t.size)
    base = 2.5 * r * np.cos(t) + 0.35j * r * np.sin(t)
    bend = rng.uniform(1.7, 2.4)
    return 1j * np.exp(-1j * bend * base / 2.5) * 2.5 / bend


def _spiral(rng, n):
    m = max(n // 2, 4)
    turns = rng.uniform(0.6, 2.0)
    theta = np.linspace(0, 2 * np.pi * turns, m)
    pitch = 1.0 / (2 * np.pi)
    outer = (1 + pitch * theta) * np.exp(1j * theta)
    inner = (1 + pitch * theta - 0.6 * pitch * 2 * np.pi) * np.exp(1j * theta)
    return np.concatenate([outer, inner[::-1]])


def _comb(rng, n):
    """A base with teeth on top, counter-clockwise; tooth k spans [k w + gap, (k + 1) w]."""
    teeth = int(np.clip(n // 4, 1, 60))
    width = 1.0 / teeth
    gap = rng.uniform(0.2, 0.8) * width
    base, height = 0.3, rng.uniform(0.5, 3.0)
    outline = [0j, 1 + 0j]
    for k in range(teeth - 1, -1, -1):
        outline += [(k + 1) * width + 1j * height, k * width + gap + 1j * height, k * width + gap + 1j * base]
        if k:
            outline.append(k * width + 1j * base)
    outline.append(1j * base)
    return np.array(outline)


_SHAPES = {"star": _star, "smooth_star": _smooth_star, "convex": _convex,
           "c_shape": _c_shape, "spiral": _spiral, "comb": _comb}


def _area(p):
    return 0.5 * float(np.sum((np.conj(p) * np.roll(p, -1)).imag))


def _segment_distances(a, b, c, d):
    """Float distance between segments a-b and c-d (broadcast), exact enough for a margin test."""
    def point_segment(p, s, e):
        edge = e - s
        t = np.clip(((np.conj(edge) * (p - s)).real) / np.maximum(np.abs(edge) ** 2, 1e-300), 0, 1)
        return np.abs(p - (s + t * edge))

    def cross(u, v):
        return (np.conj(u) * v).imag

    crossing = (np.sign(cross(b - a, c - a)) * np.sign(cross(b - a, d - a)) < 0) & \
               (np.sign(cross(d - c, a - c)) * np.sign(cross(d - c, b - c)) < 0)
    gap = np.minimum(np.minimum(point_segment(a, c, d), point_segment(b, c, d)),
                     np.minimum(point_segment(c, a, b), point_segment(d, a, b)))
    return np.where(crossing, 0.0, gap)


def certified_simple(p) -> bool:
    """Independent certificate: non-adjacent edges apart by far more than rounding, no fold-back."""
    n = p.size
    if n < 3:
        return False
    size = np.hypot(np.ptp(p.real), np.ptp(p.imag))
    margin = 1e-12 * (size + np.abs(p).max())
    a, b = p, np.roll(p, -1)
    turn = np.angle((np.roll(p, -2) - b) / (b - a))
    if np.any(np.abs(turn) > np.pi - 1e-6) or np.any(np.abs(b - a) <= 1e-8 * size):
        return False
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))
    i, j = i[keep], j[keep]
    return bool(np.all(_segment_distances(a[i], b[i], a[j], b[j]) > margin))


def _insert_near_collinear(rng, p, count):
    """Vertices inserted on edges, nudged off them by 1e-12..1e-7 of the edge length."""
    for _ in range(count):
        e = int(rng.integers(p.size))
        a, b = p[e], p[(e + 1) % p.size]
        nudge = 10 ** rng.uniform(-12, -7) * rng.choice([-1, 1])
        mid = a + rng.uniform(0.2, 0.8) * (b - a) + nudge * 1j * (b - a)
        p = np.insert(p, e + 1, mid)
    return p


def random_cage(rng, max_vertices=300):
    """(kind, vertices in the caller's orientation, details) of one random simple cage."""
    while True:
        kind = KINDS[int(rng.integers(len(KINDS)))]
        n = int(np.exp(rng.uniform(np.log(3), np.log(max_vertices))))
        if kind in ("star", "convex"):
            n = max(n, 3)
        p = _SHAPES[kind](rng, n)
        details = []
        if p.size < 300 and rng.uniform() < 0.3:
            p = _insert_near_collinear(rng, p, int(rng.integers(1, 4)))
            details.append("near-collinear")
        if rng.uniform() < 0.15:
            axis = np.exp(1j * rng.uniform(0, np.pi))
            local = p / axis
            p = (local.real + 1j * local.imag * 10 ** rng.uniform(-6, -3)) * axis
            details.append("thin")
        p = p - p.mean()
        size = np.hypot(np.ptp(p.real), np.ptp(p.imag))
        scale = 10 ** rng.uniform(-3, 4)
        p = p / size * scale * np.exp(1j * rng.uniform(0, 2 * np.pi))
        p = p + rng.uniform(0, 10) * scale * np.exp(1j * rng.uniform(0, 2 * np.pi))
        if _area(p) < 0:
            p = p[::-1]
        if not certified_simple(p) or p.size > max_vertices + 20:
            continue
        if rng.uniform() < 0.5:
            p = p[::-1].copy()
            details.append("clockwise")
        return kind, p, details


# --- query points ------------------------------------------------------------------------

def _crossings(p, z):
    a, b = p[None, :], np.roll(p, -1)[None, :]
    z = z[:, None]
    up = (a.imag <= z.imag) & (b.imag > z.imag)
    down = (a.imag > z.imag) & (b.imag <= z.imag)
    side = ((np.conj(b - a) * (z - a)).imag)
    return np.sum(up & (side > 0), axis=1) - np.sum(down & (side < 0), axis=1)


def _distance(p, z):
    return _segment_distances(z[:, None], z[:, None], p[None, :], np.roll(p, -1)[None, :]).min(axis=1)


def query_points(rng, p, count=24):
    """Points inside ``p`` (certified: crossing test and a clearance far above rounding),
    1e-9..1e-3 (relative) inside from edges and vertices, and exactly on edges and vertices."""
    ccw = p if _area(p) > 0 else p[::-1]
    n = ccw.size
    size = np.hypot(np.ptp(p.real), np.ptp(p.imag))
    tol = 1e-12 * (size + np.abs(p).max())
    found = []
    lo, hi = np.array([p.real.min(), p.imag.min()]), np.array([p.real.max(), p.imag.max()])
    xy = rng.uniform(lo, hi, (400, 2))
    z = xy[:, 0] + 1j * xy[:, 1]
    z = z[(_crossings(ccw, z) != 0)]
    z = z[_distance(ccw, z) > 1e-6 * size][: count // 3]
    found.append(z)
    e = rng.integers(n, size=count // 3)
    t = rng.uniform(0.01, 0.99, e.size)
    a, b = ccw[e], ccw[(e + 1) % n]
    d = 10 ** rng.uniform(-9, -3, e.size) * size
    near_edge = a + t * (b - a) + d * 1j * (b - a) / np.abs(b - a)
    v = rng.integers(n, size=count // 6)
    inward = 1j * (ccw[(v + 1) % n] - ccw[v]) / np.abs(ccw[(v + 1) % n] - ccw[v]) \
        + 1j * (ccw[v] - ccw[v - 1]) / np.abs(ccw[v] - ccw[v - 1])
    dv = 10 ** rng.uniform(-9, -3, v.size) * size
    near_vertex = ccw[v] + dv * inward / np.maximum(np.abs(inward), 1e-300)
    near = np.concatenate([near_edge, near_vertex])
    gap = np.concatenate([d, dv])
    ok = (_crossings(ccw, near) != 0) & (_distance(ccw, near) > 0.3 * gap) & (gap > 1e3 * tol)
    found.append(near[ok])
    on_edge = a[: count // 6] + t[: count // 6] * (b[: count // 6] - a[: count // 6])
    found.append(on_edge)
    found.append(ccw[rng.integers(n, size=2)])
    return np.concatenate(found)


# --- invariants --------------------------------------------------------------------------

class Tally:
    """Failures by kind and the worst relative error seen for each check."""

    def __init__(self):
        self.cases = 0
        self.checks = {}
        self.examples = {}

    def record(self, key, error, tolerance, where):
        count, worst, total = self.checks.get(key, (0, 0.0, 0))
        bad = not np.isfinite(error) or error > tolerance
        self.checks[key] = (count + bad, max(worst, error) if np.isfinite(error) else np.inf, total + 1)
        if bad:
            self.examples.setdefault(key, [])
            if len(self.examples[key]) < 3:
                self.examples[key].append(f"{where}: {error:.3g}")

    def failure(self, key, where):
        self.record(key, np.inf, 0.0, where)

    @property
    def failures(self):
        return {k: v for k, v in self.checks.items() if v[0] and not k[2].endswith(REPORT_ONLY)}

    def merge(self, other):
        """Add another run's tally (a worker's share of the cases) to this one."""
        self.cases += other.cases
        for key, (count, worst, total) in other.checks.items():
            mine = self.checks.get(key, (0, 0.0, 0))
            self.checks[key] = (mine[0] + count, max(mine[1], worst), mine[2] + total)
        for key, where in other.examples.items():
            self.examples[key] = (self.examples.get(key, []) + where)[:3]


def _relative(a, b, size):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)), initial=0.0)) / size


def _bind(tally, key, where, *args, **kwargs):
    try:
        deformer = bind(*args, **kwargs)
    except ValueError as error:
        tally.failure(key + ("refused",), f"{where}: {error}")
        return None
    except Exception as error:  # noqa: BLE001 - a fuzz run records crashes, it does not stop
        tally.failure(key + ("crash",), f"{where}: {type(error).__name__}: {error}")
        return None
    return deformer


def _covariance(tally, key, where, error, tol, rebind, cage, z, expected, size, rounding, condition=None):
    """Record a covariance error: within ``tol``, or within what the base problem's sensitivity to
    input errors of size ``rounding`` allows (``rebind(cage, z)`` deforms a perturbed base problem),
    or, given ``condition()`` (a least-squares matrix's condition number, built independently), what
    a backward-stable solve of it can reach: eps * condition, in the units of ``tol``."""
    allowed = tol
    if error > tol:
        generator = np.random.default_rng(zlib.crc32(where.encode()))
        spread = 0.0
        for _ in range(2):
            moved = [w + rounding * (generator.normal(size=w.size) + 1j * generator.normal(size=w.size)) / 2
                     for w in (cage, z)]
            got = rebind(*moved)
            spread = max(spread, np.inf if got is None else _relative(got, expected, size))
        tally.record(key + ("input sensitivity" + REPORT_ONLY,), spread, np.inf, where)
        allowed = max(tol, min(SENSITIVITY_FACTOR * spread, SENSITIVITY_CAP * tol))
        if condition is not None:  # built without the method under test: not capped
            kappa = condition()
            tally.record(key + ("least-squares condition" + REPORT_ONLY,), kappa, np.inf, where)
            allowed = max(allowed, np.finfo(float).eps * kappa * tol / TOLERANCE[np.complex128])
    tally.record(key + ("covariance, flat tolerance" + REPORT_ONLY,), error, tol, where)
    tally.record(key + ("covariance",), error, allowed, where)


def _rounding(rotation, shift, *arrays):
    """The size of the rounding errors of ``rotation * w + shift``, in the units of ``w``."""
    return np.finfo(float).eps * max(float(np.abs(rotation * w + shift).max()) for w in arrays) / abs(rotation)


def _far(tally, key, where, far, cage, z, targets, dtype, method, **params):
    """The cage, points and targets moved by ``far`` as rounded, and the map they must give: that
    of the same rounded numbers moved back, which is exact (Sterbenz), so only the method's own
    rounding is measured, not the input's."""
    c2, z2, t2 = cage + far, z + far, targets + far
    moved_params = {k: (v + far if k == "control_points" else v) for k, v in params.items()}
    back = {k: (v - far if k == "control_points" else v) for k, v in moved_params.items()}
    reference = _bind(tally, key, where + " [reference at the origin]", method, c2 - far, z2 - far,
                      dtype=np.complex128, **back)
    if reference is None:
        return None, None, None, None, None
    derivatives = np.ones(reference.n_derivatives) if reference.n_derivatives else None
    expected = reference.deform(t2 - far, derivatives) + far
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    return c2, z2, t2, expected, size


def check_cage_method(tally, method, cage, z, rng, where):
    """Item 2 for a cage method: rest identity, rows sum to 1, similarity covariance, CW/CCW,
    cyclic shift, far from the origin, in complex128 and complex64."""
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    targets = cage + 0.1 * size * (rng.normal(size=cage.size) + 1j * rng.normal(size=cage.size))
    rotation = np.exp(1j * rng.uniform(0, 2 * np.pi)) * 10 ** rng.uniform(-1, 1)
    shift = 5 * size * np.exp(1j * rng.uniform(0, 2 * np.pi))
    far = 1e4 * size * np.exp(1j * rng.uniform(0, 2 * np.pi))
    k = int(rng.integers(cage.size))
    for dtype in (np.complex128, np.complex64):
        tol = TOLERANCE[dtype]
        key = (method, np.dtype(dtype).name)
        base = _bind(tally, key, where, method, cage, z, dtype=dtype)
        if base is None:
            continue
        moved = base.deform(targets)
        tally.record(key + ("rest identity",), _relative(base.deform(cage), z, size), tol, where)
        tally.record(key + ("translation",), _relative(base.deform(targets + shift), moved + shift, size), tol, where)
        tally.record(key + ("similarity",), _relative(base.deform(rotation * cage + shift), rotation * z + shift,
                                                      size * abs(rotation)), tol, where)
        if dtype == np.complex128:
            tally.record(key + ("rows sum to 1",), float(np.abs(base.matrix.sum(axis=1) - 1).max()), tol, where)
            variants = {
                "covariance": (rotation * cage + shift, rotation * z + shift, rotation * targets + shift,
                               rotation * moved + shift, size * abs(rotation)),
                "orientation": (cage[::-1], z, targets[::-1], moved, size),
                "cyclic shift": (np.roll(cage, k), z, np.roll(targets, k), moved, size),
            }
        else:
            variants = {}
        variants["far from origin"] = _far(tally, key, where, far, cage, z, targets, dtype, method)
        for name, (c2, z2, t2, expected, s2) in variants.items():
            if c2 is None:
                continue
            other = _bind(tally, key, f"{where} [{name}]", method, c2, z2, dtype=dtype)
            if other is None:
                continue
            error = _relative(other.deform(t2), expected, s2)
            if name != "covariance":
                tally.record(key + (name,), error, tol, where)
                continue

            def rebind(c, w):
                again = _bind(tally, key, f"{where} [perturbed]", method, c, w, dtype=dtype)
                return None if again is None else again.deform(targets)
            _covariance(tally, key, where, error, tol, rebind, cage, z, moved, size,
                        _rounding(rotation, shift, cage, z),
                        (lambda: szego_condition(cage)) if method == "szego" else None)


def check_p2p(tally, cage, z, rng, where):
    """Item 2 for P2P: exact pins, rest identity, similarity (derivative targets follow),
    covariance, CW/CCW, cyclic shift, far from the origin."""
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    # Controls an artist could place: at least 2% of the size apart, one of them on the boundary.
    exact = bool(rng.uniform() < 0.5)
    derivative_targets = [0] if rng.uniform() < 0.5 else None
    q = 0 if derivative_targets is None else 1
    wanted = max(2, min(6, cage.size - q if exact else 6))
    controls = []
    for point in np.concatenate([z[-3:-2], z]):
        if len(controls) < wanted and all(abs(point - c) > 0.02 * size for c in controls):
            controls.append(point)
    controls = np.array(controls[1:] + controls[:1])
    p = controls.size
    points = np.concatenate([z, controls])
    targets = controls + 0.1 * size * (rng.normal(size=p) + 1j * rng.normal(size=p))
    rotation = np.exp(1j * rng.uniform(0, 2 * np.pi)) * 10 ** rng.uniform(-1, 1)
    shift = 5 * size * np.exp(1j * rng.uniform(0, 2 * np.pi))
    far = 1e4 * size * np.exp(1j * rng.uniform(0, 2 * np.pi))
    k = int(rng.integers(cage.size))
    params = dict(control_points=controls, exact=exact, derivative_targets=derivative_targets)
    ones = np.ones(q)
    amplification = None
    for dtype in (np.complex128, np.complex64):
        tol = TOLERANCE[dtype]
        key = ("p2p exact" if exact else "p2p", np.dtype(dtype).name)
        base = _bind(tally, key, where, "p2p", cage, points, dtype=dtype, **params)
        if base is None:
            continue
        if amplification is None:
            # P2P's coefficients can cancel (pins on coarse or thin cages): rounding is relative
            # to the terms summed, sum_k |G_k| |f_k - c|, not to the result; scale the tolerance.
            coefficients = np.abs(base.matrix[:, :p].astype(np.complex128))
            amplification = max(1.0, float((coefficients @ np.abs(controls - controls.mean())).max()) / size)
            tally.record(("p2p", "-", "coefficient amplification"), amplification, np.inf, where)
        tol = TOLERANCE[dtype] * amplification
        moved = base.deform(targets, ones if q else None)
        tally.record(key + ("rest identity",), _relative(base.deform(controls), points, size), tol, where)
        tally.record(key + ("similarity",), _relative(base.deform(rotation * controls + shift, rotation * ones if q else None),
                                                      rotation * points + shift, size * abs(rotation)), tol, where)
        if exact:
            tally.record(key + ("pins",), _relative(moved[-p:], targets, size), tol, where)
        c2, z2, t2, expected, s2 = _far(tally, key, where, far, cage, points, targets, dtype, "p2p", **params)
        variants = {} if c2 is None else {
            "far from origin": (c2, z2, dict(params, control_points=controls + far), t2, expected, s2)}
        if dtype == np.complex128:
            variants.update({
                "covariance": (rotation * cage + shift, rotation * points + shift,
                               dict(params, control_points=rotation * controls + shift),
                               rotation * targets + shift, rotation * moved + shift, size * abs(rotation)),
                "orientation": (cage[::-1], points, params, targets, moved, size),
                "cyclic shift": (np.roll(cage, k), points, params, targets, moved, size),
            })
        for name, (c2, z2, p2, t2, expected, s2) in variants.items():
            other = _bind(tally, key, f"{where} [{name}]", "p2p", c2, z2, dtype=dtype, **p2)
            if other is None:
                continue
            # g' of the conjugated map a g((w - b) / a) + b is g' itself: the same derivative targets.
            error = _relative(other.deform(t2, ones if q else None), expected, s2)
            if name != "covariance":
                tally.record(key + (name,), error, tol, where)
                continue

            def rebind(c, w):  # the controls are the points' tail: they move with them
                again = _bind(tally, key, f"{where} [perturbed]", "p2p", c, w, dtype=dtype,
                              **dict(params, control_points=w[-p:]))
                return None if again is None else again.deform(targets, ones if q else None)
            _covariance(tally, key, where, error, tol, rebind, cage, points, moved, size,
                        _rounding(rotation, shift, cage, points),
                        lambda: p2p_condition(cage, controls, derivative_targets))


def szego_condition(cage):
    """Condition number of Szegő's least squares (paper §3.1: the Cauchy–Green coordinates at the
    arc-length weighted boundary samples), built from the public coordinates, columns equilibrated."""
    from complex_deform.core import cauchy_green
    from complex_deform.core.geometry import make_cage
    from complex_deform.core.sampling import boundary_samples
    from complex_deform.core.szego import default_samples_per_edge

    samples = boundary_samples(make_cage(cage), default_samples_per_edge(len(cage)))
    rows = np.sqrt(samples.weights)[:, None] * cauchy_green(cage, samples.points)
    singular = np.linalg.svd(rows / np.linalg.norm(rows, axis=0), compute_uv=False)
    return float(singular[0] / singular[-1])


def p2p_condition(cage, controls, derivative_targets, samples_per_edge=4):
    """Condition number of P2P's least squares at the default settings (the pins', Fixed rotations'
    and smoothness rows, paper §3.2), built from the public coordinates."""
    from complex_deform.core import cauchy_green, cauchy_green_derivative
    from complex_deform.core.geometry import make_cage
    from complex_deform.core.p2p import DEFAULT_SMOOTHNESS
    from complex_deform.core.sampling import boundary_samples

    length = np.sqrt(abs(_area(cage)))
    samples = boundary_samples(make_cage(cage), samples_per_edge)
    rows = [cauchy_green(cage, controls),
            DEFAULT_SMOOTHNESS * length ** 1.5 * np.sqrt(samples.weights)[:, None]
            * cauchy_green_derivative(cage, samples.points, order=2)]
    if derivative_targets is not None:
        rows.append(length * cauchy_green_derivative(cage, controls[derivative_targets]))
    singular = np.linalg.svd(np.vstack(rows), compute_uv=False)
    return float(singular[0] / singular[-1])


def check_own_invariants(tally, cage, z, rng, where):
    """Mean value: rows sum to 1 and linear precision.  MLS: affine reproduces affine maps,
    similarity reproduces similarities."""
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    rotation = np.exp(1j * rng.uniform(0, 2 * np.pi)) * 10 ** rng.uniform(-1, 1)
    shift = 5 * size * np.exp(1j * rng.uniform(0, 2 * np.pi))
    key = ("mean_value", "complex128")
    mv = _bind(tally, key, where, "mean_value", cage, z, dtype=np.complex128)
    if mv is not None:
        tally.record(key + ("rest identity",), _relative(mv.deform(cage), z, size), 1e-9, where)
        tally.record(key + ("rows sum to 1",), float(np.abs(mv.matrix.sum(axis=1) - 1).max()), 1e-9, where)
    controls = z[: max(3, min(8, z.size // 3))]
    matrix = rng.normal(size=(2, 2))
    offset = rng.normal(size=2) * size

    def affine(w):
        xy = np.stack([w.real, w.imag]) - np.array([[cage.real.mean()], [cage.imag.mean()]])
        moved = matrix @ xy + offset[:, None]
        return moved[0] + 1j * moved[1]

    # An affine fit through controls that are (nearly) on one line is ill-conditioned: refusing it with a
    # message is right (issue 8 item 4), judged here by the controls' own singular values.
    xy = np.stack([controls.real - controls.real.mean(), controls.imag - controls.imag.mean()], axis=1)
    spread = np.linalg.svd(xy, compute_uv=False)
    degenerate = spread[-1] <= DEGENERATE_SPREAD * spread[0]
    for kind, target_map, scale in (("mls_affine", affine, size * np.abs(matrix).max()),
                                    ("mls_similarity", lambda w: rotation * w + shift, size * abs(rotation))):
        key = (kind, "complex128")
        if kind == "mls_affine" and degenerate:  # refused, or else it must still reproduce the map
            try:
                mls = bind(kind, None, z, control_points=controls, dtype=np.complex128)
            except InputError:
                tally.record(key + ("nearly collinear controls refused",), 0.0, 1.0, where)
                continue
        else:
            mls = _bind(tally, key, where, kind, None, z, control_points=controls, dtype=np.complex128)
        if mls is not None:
            tally.record(key + ("reproduces " + kind[4:],),
                         _relative(mls.deform(target_map(controls)), target_map(z), scale), 1e-9, where)


def run_case(tally, seed, index, own_invariants=True, max_vertices=300):
    rng = np.random.default_rng([seed, index])
    kind, cage, details = random_cage(rng, max_vertices)
    z = query_points(rng, cage)
    where = f"case {index} ({kind}, {cage.size} vertices{', ' + ', '.join(details) if details else ''})"
    tally.cases += 1
    for method in CAGE_METHODS:
        check_cage_method(tally, method, cage, z, rng, where)
    check_p2p(tally, cage, z, rng, where)
    if own_invariants:
        check_own_invariants(tally, cage, z, rng, where)


def table(tally) -> str:
    lines = [f"cases: {tally.cases}",
             f"{'method':<14} {'dtype':<10} {'check':<22} {'failures':>9} {'of':>7} {'worst error':>12}"]
    for key in sorted(tally.checks):
        method, dtype, check = key
        failures, worst, total = tally.checks[key]
        lines.append(f"{method:<14} {dtype:<10} {check:<22} {failures:>9} {total:>7} {worst:>12.3g}")
    lines.append(f"total failures: {sum(v[0] for v in tally.failures.values())}"
                 f" (rows marked{REPORT_ONLY} are not counted)")
    return "\n".join(lines)
