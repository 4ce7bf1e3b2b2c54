"""Harmonic coordinates (Joshi et al. 2007), a real baseline.

The coordinate of cage vertex ``j`` is the solution of Laplace's equation
inside the cage whose boundary values are the piecewise-linear hat function
of vertex ``j``.  There is no closed form, so it is discretised with
quadratic (P2) finite elements on a graded, conforming Delaunay mesh of the
cage interior.

* **Why finite elements.**  Constants and linear functions lie in the
  element space and the hat data are exactly linear on every boundary
  segment, so partition of unity, linear precision and interpolation at the
  vertices hold to solver precision, not just to discretisation error.
  Evaluating at an arbitrary point is interpolation within its triangle,
  also where the boundary cuts the grid; that made elements simpler than
  Shortley–Weller finite differences.
* **Why quadratic.**  The hat data have kinks at the vertices, slope jumps
  of about ``2 / l`` for edges of length ``l``, so the solution bends
  sharply in a layer about one edge deep along the whole boundary.  At
  n = 272, linear elements with as many unknowns were about three times
  less accurate (their error falls like spacing**2, not spacing**3).
  Quadratic elements lose the discrete maximum principle, so values stay
  in [0, 1] only up to discretisation error.
* **Mesh size.**  P2 interpolation errs by about ``spacing**3 * |u'''|``.
  Near the boundary ``|u'''|`` is about ``1 / (l rho**2)`` at a distance
  ``rho`` from the nearest vertex, deeper inside about ``l / d**4`` at a
  distance ``d`` from the boundary; spreading the error evenly gives the
  target spacing ``s l ((rho / l)**(2/3) + INTERIOR (d / l)**(4/3))``,
  clipped to ``[h / 2**LEVELS, h]`` with ``h`` = the larger bounding-box
  side / ``resolution`` and ``s`` proportional to ``h`` (``SPACING`` at the
  default resolution, which makes ``h`` about the median edge length /
  ``EDGE_CELLS``).  Doubling ``resolution`` halves every spacing, so
  refinement studies mean what they say.
* **Mesh.**  Interior nodes are the centres of the leaves of a quadtree
  whose cells are split until they are no larger than the target spacing at
  their centre; leaves nearer than half their size to the boundary are left
  out (no slivers).  The boundary is bisected until no segment is longer
  than the target spacing at its midpoint.  ``scipy.spatial.Delaunay``
  triangulates all nodes; boundary segments that are not edges of it are
  split and the nodes triangulated again until the mesh conforms, and the
  triangles inside are kept.
* **Solve.**  The interior stiffness matrix is factorised once (``splu``) and
  the ``n`` right-hand sides are solved in blocks of columns, each block
  interpolated to the query points straight away, so the whole nodal
  solution is never held at once.

SciPy is imported inside the functions: Blender ships without it.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .geometry import (
    BOUNDARY_TOL,
    Cage,
    as_points,
    boundary_distance,
    check_inside,
    make_cage,
    project_onto_segments,
    winding_numbers,
)

# The default resolution makes h about the median edge length / EDGE_CELLS,
# within [MIN_RESOLUTION, MAX_RESOLUTION].
EDGE_CELLS = 1.4
MIN_RESOLUTION = 24
MAX_RESOLUTION = 320
# The size field's factors at the default resolution (see the module notes).
SPACING = 0.25
INTERIOR = 0.8
# Halvings of h towards the vertices: the finest spacing is h / 2**LEVELS.
LEVELS = 5
# Leaves nearer than GAP * (their size) to the boundary are left out.
GAP = 0.5
# Interior nodes move by up to this fraction of h (see _interior_nodes).
JITTER = 1e-6
# Right-hand sides solved per block: SuperLU is fastest on narrow blocks,
# and the nodal solution held at once stays small.
SOLVE_BLOCK = 16
# Rounds of boundary-segment splitting before giving up on conformity.
MAX_SPLIT_ROUNDS = 40
# The most mesh nodes harmonic builds: the sparse factorisation's time and
# memory grow faster than the nodes (65,000 nodes: 9 s, 650 MB; 17,000:
# 1.4 s, 190 MB), so this keeps a bind within a few seconds on any cage.
MAX_NODES = 30_000
# The most nodes x cage vertices: the solves cost one pair of triangular
# solves per cage vertex (13,000 nodes x 300 vertices: 2.6 s of solves on a busy machine).
MAX_NODE_COLUMNS = 3_000_000
# With the default resolution, a mesh over the budget is retried this many
# times at a coarser resolution (scaled to fit, down to COARSEST) before it is refused.
COARSER_TRIES = 3
COARSEST = 8
# Peak bytes per mesh node (mesh, P2 elements, factorisation), measured with
# some margin; the memory limit of a bind is checked against it.
BYTES_PER_NODE = 12_000


def harmonic(cage, z, resolution: int | None = None, memory_limit: int | None = None) -> np.ndarray:
    """Harmonic coordinates ``(m, n)`` float64 of points ``z`` inside ``cage``.

    ``resolution`` is the number of cells of the coarsest mesh spacing
    across the cage's larger bounding-box side (the mesh is finer towards
    the boundary).  The default, :func:`default_resolution`, follows the
    cage's edge lengths and gives errors of about 1e-3 (more next to sharp
    reflex corners, where the solution is singular); doubling it
    halves every spacing, divides the error by about 8 and multiplies the
    work by about 4.  Columns follow the caller's vertex order.  Raises
    ``ValueError`` for points outside the cage: harmonic coordinates are
    only defined inside.  The mesh is refused (an ``InputError``, before it
    is triangulated or solved) when it would need more than ``MAX_NODES``
    nodes (fewer for cages with many vertices, see ``MAX_NODE_COLUMNS``) or
    more than ``memory_limit`` bytes of work; with the default resolution a
    coarser one that fits is tried first.
    """
    cage = make_cage(cage)
    z = as_points(z, "points")
    chosen = resolution is None
    resolution = default_resolution(cage) if chosen else _check_resolution(resolution)
    check_inside(cage, z, "points")
    elements = _QuadraticElements(_fitting_mesh(cage, resolution, memory_limit, coarsen=chosen))
    interpolate = elements.interpolation(z)
    # Written straight into the caller's column order: no (m, n) copy at the end.
    caller_column = cage.from_caller(np.arange(cage.n))
    out = np.empty((z.size, cage.n), dtype=np.float64)
    for columns, nodal in elements.solve_blocks():
        out[:, caller_column[columns]] = interpolate @ nodal
    return out


def _fitting_mesh(cage: Cage, resolution: int, memory_limit, coarsen: bool) -> "_Mesh":
    """The mesh at ``resolution``, or (``coarsen``) at the finest coarser one within the budget."""
    for attempt in range(COARSER_TRIES + 1):
        budget = _NodeBudget(cage.n, resolution, memory_limit)
        try:
            return _Mesh.build(cage, resolution, budget)
        except _OverBudget as over:
            # Nodes grow about like resolution**2: scale it to fit, with a margin.
            smaller = int(resolution * 0.9 * np.sqrt(budget.limit / over.nodes))
            if not coarsen or attempt == COARSER_TRIES or smaller >= resolution or smaller < COARSEST:
                raise InputError(over.message) from None
            resolution = smaller
    raise AssertionError("unreachable")


def default_resolution(cage) -> int:
    """Cells across the larger bounding-box side that make ``h`` about the
    median edge length / ``EDGE_CELLS``: the boundary layer, not the box,
    sets the accuracy, so a cage with many short edges needs a finer grid.
    """
    cage = make_cage(cage)
    width = max(np.ptp(cage.vertices.real), np.ptp(cage.vertices.imag))
    cells = EDGE_CELLS * width / np.median(np.abs(cage.edges))
    return int(np.clip(np.ceil(cells), MIN_RESOLUTION, MAX_RESOLUTION))


def _check_resolution(resolution) -> int:
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise InputError(f"resolution must be an integer number of grid cells, got {resolution!r}")
    if resolution < 4:
        raise InputError(f"resolution must be at least 4 grid cells, got {resolution}")
    return int(resolution)


class _OverBudget(InputError):
    """A mesh over its node budget (``harmonic`` turns it into an ``InputError``)."""

    def __init__(self, nodes: int, message: str):
        super().__init__(message)
        self.nodes, self.message = nodes, message


class _NodeBudget:
    """How many mesh nodes a bind may build: ``MAX_NODES``, fewer for many cage
    vertices (``MAX_NODE_COLUMNS``) or under a memory limit."""

    def __init__(self, n: int, resolution: int, memory_limit: int | None):
        self.resolution = resolution
        self.work_limit = min(MAX_NODES, MAX_NODE_COLUMNS // max(n, 1))
        self.limit = self.work_limit
        self.memory_limit = memory_limit
        if memory_limit is not None:
            self.limit = min(self.limit, max(int(memory_limit) // BYTES_PER_NODE, 0))

    def check(self, nodes: int) -> None:
        """Refuse a mesh of ``nodes`` nodes before any work on it."""
        if nodes <= self.limit:
            return
        if self.limit < self.work_limit:
            raise _OverBudget(nodes, 
                f"harmonic: the mesh needs more than {nodes} nodes, about {nodes * BYTES_PER_NODE / 2**20:.0f} "
                f"MiB, over the memory limit of {self.memory_limit / 2**20:.0f} MiB; raise memory_limit, "
                "use fewer mesh vertices, or pick Mean Value (the closest baseline)"
            )
        raise _OverBudget(nodes, (
            f"harmonic: the cage needs a mesh of more than {nodes} nodes (the most is {self.limit} for "
            f"a cage of this many points) at resolution {self.resolution}: it has parts far thinner than it "
            "is long, or many short edges; widen its thin parts, use fewer cage points, or pick Mean Value "
            "(the closest baseline)"
        ))



def _xy(points: np.ndarray) -> np.ndarray:
    return np.column_stack([points.real, points.imag])


class _SizeField:
    """Target mesh spacing at points a known distance from the boundary (module notes)."""

    def __init__(self, cage: Cage, resolution: int):
        from scipy.spatial import cKDTree

        lengths = np.abs(cage.edges)
        self.h = max(np.ptp(cage.vertices.real), np.ptp(cage.vertices.imag)) / resolution
        self.factor = SPACING * default_resolution(cage) / resolution
        # Each vertex's length scale: its shorter edge.
        self.local = np.minimum(lengths, np.roll(lengths, 1))
        self.vertices = cKDTree(_xy(cage.vertices))

    def __call__(self, points: np.ndarray, distance) -> np.ndarray:
        rho, nearest = self.vertices.query(_xy(points))
        local = self.local[nearest]
        shape = (rho / local) ** (2 / 3) + INTERIOR * (distance / local) ** (4 / 3)
        return np.clip(self.factor * local * shape, self.h / 2**LEVELS, self.h)


class _Boundary:
    """Boundary nodes as (edge, parameter) pairs, in counter-clockwise order.

    Node ``k`` lies on cage edge ``edge[k]`` at parameter ``t[k]`` in [0, 1);
    every cage vertex is a node (``t = 0``).  Segment ``k`` joins node ``k``
    to node ``k + 1`` (cyclically).
    """

    def __init__(self, cage: Cage, edge: np.ndarray, t: np.ndarray):
        self.cage, self.edge, self.t = cage, edge, t

    @classmethod
    def resampled(cls, cage: Cage, size: _SizeField, budget: "_NodeBudget") -> "_Boundary":
        """Bisect the cage edges until no segment is longer than the target spacing."""
        boundary = cls(cage, np.arange(cage.n), np.zeros(cage.n))
        while True:
            ends = boundary.points
            following = np.roll(ends, -1)
            long = np.abs(following - ends) > size(0.5 * (ends + following), 0.0)
            if not long.any():
                return boundary
            budget.check(boundary.size + np.count_nonzero(long))
            boundary = boundary.split(np.flatnonzero(long))

    @property
    def points(self) -> np.ndarray:
        return self.cage.vertices[self.edge] + self.t * self.cage.edges[self.edge]

    @property
    def size(self) -> int:
        return self.edge.size

    def split(self, segments: np.ndarray) -> "_Boundary":
        """Insert the midpoint of each listed segment."""
        following = (segments + 1) % self.size
        t_next = np.where(self.edge[following] == self.edge[segments], self.t[following], 1.0)
        new_t = 0.5 * (self.t[segments] + t_next)
        order = np.argsort(np.concatenate([np.arange(self.size), segments + 0.5]), kind="stable")
        edge = np.concatenate([self.edge, self.edge[segments]])[order]
        return _Boundary(self.cage, edge, np.concatenate([self.t, new_t])[order])

    def hat_values(self, at_midpoints: bool = False):
        """Sparse ``(nodes, n)``: each cage vertex's hat function at the nodes.

        With ``at_midpoints``, at the segments' midpoints instead.
        """
        from scipy import sparse

        t = self.t
        if at_midpoints:
            following = np.roll(t, -1)
            t = 0.5 * (t + np.where(np.roll(self.edge, -1) == self.edge, following, 1.0))
        rows = np.arange(self.size)
        return sparse.csr_matrix(
            (np.concatenate([1.0 - t, t]),
             (np.concatenate([rows, rows]), np.concatenate([self.edge, (self.edge + 1) % self.cage.n]))),
            shape=(self.size, self.cage.n),
        )


def _interior_nodes(cage: Cage, size: _SizeField) -> np.ndarray:
    """Centres of the quadtree leaves inside the cage and clear of its boundary.

    Level-0 cells of side ``h`` cover the bounding box; a cell is split while
    it is larger than the target spacing at its centre (up to ``LEVELS``
    times).  A cell that is clear of the boundary passes its inside/outside
    status to its children, so the winding number is only computed for
    cells the boundary passes near.
    """
    z, h = cage.vertices, size.h
    span = np.array([np.ptp(z.real), np.ptp(z.imag)])
    counts = np.ceil(span / h).astype(int) + 1
    # Centre the grid of cells on the bounding box so that it is symmetric in it.
    corner = np.array([z.real.min(), z.imag.min()]) - 0.5 * (counts * h - span)
    x = corner[0] + h * (np.arange(counts[0]) + 0.5)
    y = corner[1] + h * (np.arange(counts[1]) + 0.5)
    centres = (x[None, :] + 1j * y[:, None]).ravel()
    inside = np.full(centres.size, -1)  # 1 inside, 0 outside, -1 unknown
    quarter = np.array([1 + 1j, 1 - 1j, -1 + 1j, -1 - 1j]) / 4
    kept = []
    for level in range(LEVELS + 1):
        side = h / 2**level
        distance = boundary_distance(z, centres)
        unknown = inside < 0
        inside[unknown] = winding_numbers(z, centres[unknown]) != 0
        clear = distance > side / np.sqrt(2)
        split = size(centres, distance) < side if level < LEVELS else np.zeros(centres.size, bool)
        split &= (inside == 1) | ~clear  # a cell wholly outside needs no children
        leaf = ~split & (inside == 1) & (distance >= GAP * side)
        kept.append(centres[leaf])
        parents = np.flatnonzero(split)
        centres = (centres[parents, None] + side * quarter[None, :]).ravel()
        inside = np.repeat(np.where(clear[parents], inside[parents], -1), 4)
    nodes = np.concatenate(kept)
    # Lattice points are cocircular in fours, which slows Qhull down; a
    # deterministic jitter far below the spacing makes them generic.
    jitter = np.random.default_rng(0).uniform(-1, 1, (2, nodes.size)) * (JITTER * h)
    return nodes + (jitter[0] + 1j * jitter[1])


class _Mesh:
    """A conforming triangle mesh of the cage interior.

    ``nodes`` are the boundary nodes first (in boundary order), then the
    interior nodes; ``triangles`` are the triangles inside the cage, and
    ``sides[t, j]`` is the boundary segment that side ``j`` of triangle ``t``
    is, or -1 (side ``j`` is the one opposite corner ``j``).
    """

    def __init__(self, cage: Cage, boundary: _Boundary, nodes, triangulation, inside, sides):
        self.cage = cage
        self.boundary = boundary
        self.nodes = nodes
        self.triangulation = triangulation
        self.index = np.full(inside.size, -1)  # Delaunay simplex -> inside triangle
        self.index[inside] = np.arange(np.count_nonzero(inside))
        self.triangles = triangulation.simplices[inside]
        self.sides = sides[inside]

    @classmethod
    def build(cls, cage: Cage, resolution: int, budget: "_NodeBudget | None" = None) -> "_Mesh":
        from scipy.spatial import Delaunay

        budget = budget or _NodeBudget(cage.n, resolution, None)
        size = _SizeField(cage, resolution)
        boundary = _Boundary.resampled(cage, size, budget)
        interior = _interior_nodes(cage, size)
        for _ in range(MAX_SPLIT_ROUNDS):
            # Checked before each triangulation: a thin cage grows the boundary every round.
            budget.check(boundary.size + interior.size)
            nodes = np.concatenate([boundary.points, interior])
            triangulation = Delaunay(_xy(nodes))
            sides = _side_segments(triangulation.simplices, boundary.size)
            found = np.bincount(sides[sides >= 0], minlength=boundary.size)
            missing = np.flatnonzero(found == 0)
            if missing.size == 0:
                break
            boundary = boundary.split(missing)
        else:
            raise InputError(
                f"harmonic: the mesh did not conform to the cage after {MAX_SPLIT_ROUNDS} "
                f"rounds of refinement; the cage has features far finer than the grid "
                f"(resolution {resolution}): raise resolution or simplify the cage"
            )
        inside = _triangles_inside(cage, nodes, triangulation, sides)
        _set_barycentric_transforms(triangulation)
        return cls(cage, boundary, nodes, triangulation, inside, sides)

    def locate(self, z: np.ndarray):
        """Inside triangle of each point and its barycentric coordinates.

        Points on the boundary (within ``BOUNDARY_TOL``) get -1: the caller
        gives them the boundary data.  ``find_simplex`` is slow for them
        (it falls back on a search through every triangle) and needs them
        no more than they need it.
        """
        triangle = np.full(z.size, -1)
        rest = np.flatnonzero(~self._near_boundary(z))
        # find_simplex walks from the previous point's triangle: visiting the
        # points in a spatially coherent order keeps the walks short.
        order = rest[_serpentine_order(z[rest], np.sqrt(self.triangles.shape[0]))]
        simplex = self.triangulation.find_simplex(_xy(z[order]))
        triangle[order] = np.where(simplex >= 0, self.index[simplex], -1)
        found = triangle >= 0
        weights = np.zeros((z.size, 3))
        weights[found] = _barycentric(self.nodes[self.triangles[triangle[found]]], z[found])
        return triangle, weights


    def _near_boundary(self, z: np.ndarray) -> np.ndarray:
        """True for points within ``BOUNDARY_TOL`` of a segment next to their nearest boundary node."""
        from scipy.spatial import cKDTree

        ends = self.boundary.points
        _, k = cKDTree(_xy(ends)).query(_xy(z))
        close = np.zeros(z.size, bool)
        for start in (k - 1, k):
            _, foot = project_onto_segments(z, ends[start], ends[(start + 1) % ends.size])
            close |= np.abs(z - foot) <= BOUNDARY_TOL * self.cage.scale
        return close


class _QuadraticElements:
    """P2 elements on a mesh: degrees of freedom at the nodes and side midpoints.

    ``dofs[t]`` lists triangle ``t``'s six: its corners, then the midpoints
    of its sides 0, 1, 2.  Boundary degrees of freedom (boundary nodes and
    the midpoints of boundary segments) carry the hat data.
    """

    def __init__(self, mesh: _Mesh):
        from scipy import sparse

        self.mesh = mesh
        triangles, n_nodes = mesh.triangles, mesh.nodes.size
        a, b = np.roll(triangles, -1, axis=1), np.roll(triangles, -2, axis=1)
        keys = np.minimum(a, b).astype(np.int64) * n_nodes + np.maximum(a, b)
        unique, side_dof = np.unique(keys, return_inverse=True)
        self.dofs = np.concatenate([triangles, n_nodes + side_dof.reshape(triangles.shape)], axis=1)
        self.size = n_nodes + unique.size
        # The boundary's degrees of freedom and their hat values.
        segment_dof = np.full(mesh.boundary.size, -1)
        on_boundary = mesh.sides >= 0
        segment_dof[mesh.sides[on_boundary]] = self.dofs[:, 3:][on_boundary]
        meshed = segment_dof >= 0  # every segment, unless its triangle was flat
        self.fixed = np.concatenate([np.arange(mesh.boundary.size), segment_dof[meshed]])
        self.fixed_values = sparse.vstack([
            mesh.boundary.hat_values(), mesh.boundary.hat_values(at_midpoints=True)[meshed]
        ]).tocsc()
        free = np.ones(self.size, bool)
        free[self.fixed] = False
        self.free = np.flatnonzero(free)

    def stiffness(self):
        """``K_pq = integral of grad phi_p . grad phi_q``, by the side-midpoint rule.

        The rule is exact here: the gradients are linear, their products
        quadratic.  ``grad lambda_k = i (c - b) / (2 A)`` for the corners
        ``b, c`` after ``k`` and the signed area ``A``.
        """
        from scipy import sparse

        corners = self.mesh.nodes[self.mesh.triangles]
        after, next_after = np.roll(corners, -1, axis=1), np.roll(corners, -2, axis=1)
        area = 0.5 * (np.conj(corners[:, 1] - corners[:, 0]) * (corners[:, 2] - corners[:, 0])).imag
        grad = 1j * (next_after - after) / (2 * area[:, None])
        local = np.zeros((corners.shape[0], 6, 6))
        for quadrature in range(3):
            lam = np.full(3, 0.5)
            lam[quadrature] = 0.0
            g = _basis_gradients(lam, grad)
            local += (np.abs(area) / 3)[:, None, None] * (np.conj(g[:, :, None]) * g[:, None, :]).real
        rows = np.repeat(self.dofs, 6, axis=1).ravel()
        cols = np.tile(self.dofs, (1, 6)).ravel()
        return sparse.csr_matrix((local.ravel(), (rows, cols)), shape=(self.size, self.size))

    def solve_blocks(self):
        """Yield ``(columns, values at every degree of freedom)`` block by block."""
        from scipy.sparse.linalg import splu

        stiffness = self.stiffness()
        free_rows = stiffness[self.free]
        coupling = free_rows[:, self.fixed]
        factor = None
        if self.free.size:
            # Symmetric positive definite: a symmetric ordering and no pivoting.
            factor = splu(free_rows[:, self.free].tocsc(), permc_spec="MMD_AT_PLUS_A",
                          diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        n = self.mesh.cage.n
        for start in range(0, n, SOLVE_BLOCK):
            columns = slice(start, min(start + SOLVE_BLOCK, n))
            data = self.fixed_values[:, columns].toarray()
            values = np.empty((self.size, data.shape[1]))
            values[self.fixed] = data
            if factor is not None:
                values[self.free] = factor.solve(np.asfortranarray(-(coupling @ data)))
            yield columns, values

    def interpolation(self, z: np.ndarray):
        """Sparse ``(m, dofs)`` matrix evaluating the P2 interpolant at ``z``.

        A point that is in no inside triangle is on the boundary (within the
        tolerance ``check_inside`` allows); it gets the hat data at its
        nearest boundary point, which is what the triangles there give too.
        """
        from scipy import sparse

        triangle, lam = self.mesh.locate(z)
        rows = np.flatnonzero(triangle >= 0)
        stray = np.flatnonzero(triangle < 0)
        stray_dofs, stray_weights = self._boundary_rows(z[stray])
        return sparse.csr_matrix(
            (np.concatenate([_basis_values(lam[rows]).ravel(), stray_weights.ravel()]),
             (np.concatenate([np.repeat(rows, 6), np.repeat(stray, 2)]),
              np.concatenate([self.dofs[triangle[rows]].ravel(), stray_dofs.ravel()]))),
            shape=(z.size, self.size),
        )

    def _boundary_rows(self, z: np.ndarray):
        """Vertex nodes and weights of linear interpolation along the nearest cage edge."""
        cage = self.mesh.cage
        vertex_node = np.flatnonzero(self.mesh.boundary.t == 0)
        nodes = np.empty((z.size, 2), dtype=np.int64)
        weights = np.empty((z.size, 2))
        for start in range(0, z.size, 4096):
            p = z[start:start + 4096, None]
            along, foot = project_onto_segments(p, cage.vertices, cage.vertices + cage.edges)
            e = np.argmin(np.abs(p - foot), axis=1)
            s = along[np.arange(e.size), e]
            nodes[start:start + e.size] = vertex_node[np.stack([e, (e + 1) % cage.n], axis=1)]
            weights[start:start + e.size] = np.stack([1.0 - s, s], axis=1)
        return nodes, weights


def _basis_values(lam: np.ndarray) -> np.ndarray:
    """P2 basis at barycentric coordinates ``(m, 3)``: corners, then side midpoints."""
    after, next_after = np.roll(lam, -1, axis=1), np.roll(lam, -2, axis=1)
    return np.concatenate([lam * (2 * lam - 1), 4 * after * next_after], axis=1)


def _basis_gradients(lam: np.ndarray, grad: np.ndarray) -> np.ndarray:
    """Gradients ``(T, 6)`` (complex) of the P2 basis at one barycentric point ``lam``."""
    after, next_after = np.roll(lam, -1), np.roll(lam, -2)
    g_after, g_next_after = np.roll(grad, -1, axis=1), np.roll(grad, -2, axis=1)
    return np.concatenate(
        [(4 * lam - 1) * grad, 4 * (after * g_next_after + next_after * g_after)], axis=1
    )


def _serpentine_order(z: np.ndarray, rows: float) -> np.ndarray:
    """An order that sweeps the points row by row, alternating direction."""
    if z.size == 0:
        return np.zeros(0, dtype=np.int64)
    height = max(np.ptp(z.imag), 1e-300)
    row = np.minimum(np.floor((z.imag - z.imag.min()) / height * rows), rows - 1)
    along = np.where(row % 2 == 0, z.real, -z.real)
    return np.lexsort((along, row))


def _side_segments(simplices: np.ndarray, n_boundary: int) -> np.ndarray:
    """``(T, 3)``: the boundary segment that each triangle side is, or -1.

    Side ``j`` of a triangle is the one opposite its corner ``j`` (the
    convention of ``Delaunay.neighbors``); segment ``k`` joins boundary nodes
    ``k`` and ``k + 1``, which are the first ``n_boundary`` nodes.
    """
    a = np.roll(simplices, -1, axis=1)
    b = np.roll(simplices, -2, axis=1)
    both = (a < n_boundary) & (b < n_boundary)
    forward = both & ((b - a) % n_boundary == 1)
    backward = both & ((a - b) % n_boundary == 1)
    return np.where(forward, a, np.where(backward, b, -1))


def _triangles_inside(cage: Cage, nodes: np.ndarray, triangulation, sides: np.ndarray) -> np.ndarray:
    """True for the (non-flat) triangles inside the cage.

    In a conforming mesh the boundary segments cut the triangles into
    connected regions that are each wholly inside or outside, so one
    triangle's centroid decides for its whole region.
    """
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    simplices = triangulation.simplices
    count = simplices.shape[0]
    neighbours = triangulation.neighbors
    linked = (neighbours >= 0) & (sides < 0)
    rows = np.repeat(np.arange(count), 3).reshape(count, 3)[linked]
    graph = sparse.csr_matrix((np.ones(rows.size), (rows, neighbours[linked])), shape=(count, count))
    _, region = connected_components(graph, directed=False)
    corners = nodes[simplices]
    area = 0.5 * np.abs((np.conj(corners[:, 1] - corners[:, 0]) * (corners[:, 2] - corners[:, 0])).imag)
    # The largest triangle of each region represents it.
    order = np.lexsort((-area, region))
    first = order[np.r_[True, region[order][1:] != region[order][:-1]]]
    region_inside = np.zeros(region.max() + 1, bool)
    region_inside[region[first]] = winding_numbers(cage.vertices, corners[first].mean(axis=1)) != 0
    return region_inside[region] & (area > 1e-12 * cage.scale**2)


def _set_barycentric_transforms(triangulation) -> None:
    """Give ``find_simplex`` its per-triangle transforms, computed in one vectorised pass.

    SciPy computes them one small LAPACK call per triangle; with a
    multithreaded BLAS on a busy machine that took 2 s instead of 0.07 s
    for 43,000 triangles, and dominated a bind.  The layout is SciPy's
    documented ``Delaunay.transform``: ``T^-1`` with ``T = [r_0 - r_2,
    r_1 - r_2]`` as columns, then ``r_2``; NaN for (nearly) flat triangles.
    """
    if getattr(triangulation, "_transform", "absent") is not None:
        return  # another SciPy layout, or already computed: leave it to SciPy
    corners = triangulation.points[triangulation.simplices]
    last = corners[:, 2]
    t = np.stack([corners[:, 0] - last, corners[:, 1] - last], axis=2)  # (T, 2, 2), columns r_j - r_2
    det = t[:, 0, 0] * t[:, 1, 1] - t[:, 0, 1] * t[:, 1, 0]
    inverse = np.stack([np.stack([t[:, 1, 1], -t[:, 0, 1]], 1), np.stack([-t[:, 1, 0], t[:, 0, 0]], 1)], 1)
    norm = np.abs(t).sum(axis=1).max(axis=1)  # the 1-norm; the adjugate has the same
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse /= det[:, None, None]
        flat = ~(np.abs(det) > np.finfo(float).eps * norm * norm)
    inverse[flat] = np.nan
    triangulation._transform = np.ascontiguousarray(np.concatenate([inverse, last[:, None, :]], axis=1))


def _barycentric(corners: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(m, 3)`` of points in their triangles."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]

    def cross(u, v):
        return (np.conj(u) * v).imag

    total = cross(b - a, c - a)
    wb = cross(z - a, c - a) / total
    wc = cross(b - a, z - a) / total
    return np.stack([1.0 - wb - wc, wb, wc], axis=1)
