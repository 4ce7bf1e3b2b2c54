"""P2P Rigid benchmark: frame and bind times against P2P, and a quality table.

    python -m benchmarks.bench_p2p_rigid [--quick]

Speed (issue #10's targets): a playback frame (solve + deform, warm-started
from the previous frame) at the paper's size (12000 vertices, 272-point cage,
26 controls) and at the Add Cage default (4000, 24, 6), medians beside P2P's
frame and bind in the same process.  Quality: on a limb swung 90 degrees, a
limb pulled 25 % longer (alone, as the figure's arm, and as a standing
figure's arm), a fin dragged far and the standing figure's leg kicked out,
the singular values of the Jacobian over the area (a uniform grid inside
the shape) and the pin error, for P2P, P2P Rigid and MLS Rigid.  The poses
are shared with the tests.  Drags: one empty dragged on a 24-point cage, where
P2P Rigid first holds back and how far its pins end from their targets.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from benchmarks.bench_core import controls_inside, lady_cage, median_seconds, points_inside
from complex_deform.core import bind
from complex_deform.core.geometry import winding_numbers


def densify(outline, step: float) -> np.ndarray:
    """A polygon through ``outline`` with vertices about ``step`` apart."""
    points = []
    for a, b in zip(outline, outline[1:] + outline[:1]):
        k = max(1, int(np.ceil(abs(b - a) / step)))
        points.extend(a + (b - a) * np.arange(k) / k)
    return np.array(points)


def grid_inside(cage: np.ndarray, h: float) -> np.ndarray:
    """A square grid of spacing ``h`` inside the cage: its points stand for equal areas."""
    # Offset by a little more than half a cell so that no point lands on a cage vertex.
    x = np.arange(cage.real.min() + 0.53 * h, cage.real.max(), h)
    y = np.arange(cage.imag.min() + 0.47 * h, cage.imag.max(), h)
    grid = (x[None, :] + 1j * y[:, None]).ravel()
    return grid[winding_numbers(cage, grid) != 0]


def turn(points, centre, angle):
    return centre + (points - centre) * np.exp(1j * angle)


class Pose:
    """A cage, controls, their targets and a grid of mesh points."""

    def __init__(self, name, outline, step, controls, targets):
        self.name = name
        self.cage = densify(outline, step)
        self.controls = np.asarray(controls, complex)
        self.targets = np.asarray(targets, complex)
        self.size = max(np.ptp(self.cage.real), np.ptp(self.cage.imag))

    def points(self, h=0.04):
        return grid_inside(self.cage, h)


FIGURE_OUTLINE = [0, 2, 2 + 1.2j, 5 + 1.2j, 5 + 1.8j, 2 + 1.8j, 2 + 2j, 2j]  # a 2 x 2 body, a 3 x 0.6 arm


def figure_arm() -> Pose:
    """A body with a long arm, the arm swung 90 degrees up about the shoulder."""
    controls = np.array([0.5 + 0.5j, 1.5 + 0.5j, 0.5 + 1.5j, 1.5 + 1.5j, 3.5 + 1.5j, 4.7 + 1.5j])
    targets = controls.copy()
    targets[4:] = turn(controls[4:], 2 + 1.5j, np.pi / 2)
    return Pose("limb swung 90 deg", FIGURE_OUTLINE, 0.15, controls, targets)


def stretched_bar(factor: float = 1.25) -> Pose:
    """A 4 x 1 limb, the pins at one end pulled so that the pinned span is 25 % longer."""
    controls = np.array([0.2 + 0.2j, 0.2 + 0.8j, 3.8 + 0.2j, 3.8 + 0.8j])
    targets = controls.copy()
    targets[2:] += (factor - 1) * 3.6
    return Pose("limb pulled 25 % longer", [0, 4, 4 + 1j, 1j], 0.1, controls, targets)


def mermaid_fin() -> Pose:
    """A body, a thin tail and a fin; the fin dragged half the shape's length, up and around."""
    controls = np.array([0.4 + 0.3j, 1.6 + 0.3j, 0.4 + 0.7j, 1.6 + 0.7j, 4.35 + 0.5j])
    targets = controls.copy()
    targets[4] = turn(controls[4], 2 + 0.5j, np.pi / 3)
    outline = [0, 2, 2 + 0.3j, 4 + 0.3j, 4.1 - 0.2j, 4.6 - 0.3j, 4.6 + 1.3j, 4.1 + 1.2j,
               4 + 0.7j, 2 + 0.7j, 2 + 1j, 1j]
    return Pose("fin dragged far", outline, 0.12, controls, targets)


def arm_pulled(factor: float = 1.25) -> Pose:
    """The figure's arm pulled 25 % longer about the shoulder (the body pinned): a limb that is
    part of a shape, against ``stretched_bar``, a shape that is all limb."""
    pose = figure_arm()
    shoulder = 2 + 1.5j
    targets = pose.controls.copy()
    targets[4:] = shoulder + factor * (pose.controls[4:] - shoulder)
    return Pose("arm pulled 25 % longer", FIGURE_OUTLINE, 0.15, pose.controls, targets)


# A standing figure in a T-pose, firefighter-like: legs, a torso, a head and two arms (each arm
# a tenth of the area, each leg a sixth); empties where an artist puts Puppet Warp's pins (feet,
# knees, hips, chest, head, elbows, hands).
PERSON_OUTLINE = [0.05, 0.45, 0.45 + 1.4j, 0.55 + 1.4j, 0.55, 0.95, 0.95 + 1.5j, 1 + 1.5j, 1 + 2.6j,
                  2.2 + 2.6j, 2.2 + 2.9j, 1 + 2.9j, 1 + 3j, 0.7 + 3j, 0.7 + 3.5j, 0.3 + 3.5j, 0.3 + 3j, 3j,
                  2.9j, -1.2 + 2.9j, -1.2 + 2.6j, 2.6j, 1.5j, 0.05 + 1.5j]
PERSON_CONTROLS = np.array([0.25 + 0.2j, 0.75 + 0.2j, 0.25 + 0.75j, 0.75 + 0.75j, 0.5 + 1.7j, 0.5 + 2.5j,
                            0.5 + 3.3j, -0.5 + 2.75j, -1.05 + 2.75j, 1.5 + 2.75j, 2.05 + 2.75j])
PERSON_RIGHT_ARM, PERSON_RIGHT_LEG = [9, 10], [1, 3]  # elbow and hand; foot and knee
PERSON_SHOULDER = 1 + 2.75j  # the right arm's corner at the torso


def person_arm_pulled(factor: float = 1.25) -> Pose:
    """The standing figure's right arm pulled 25 % longer about its shoulder: a limb that is a
    small part of a character, against ``arm_pulled`` (a third of the shape) and
    ``stretched_bar`` (all of it)."""
    targets = PERSON_CONTROLS.copy()
    targets[PERSON_RIGHT_ARM] = PERSON_SHOULDER + factor * (PERSON_CONTROLS[PERSON_RIGHT_ARM] - PERSON_SHOULDER)
    return Pose("person's arm pulled 25 %", PERSON_OUTLINE, 0.1, PERSON_CONTROLS, targets)


def person_kick(angle: float = np.pi / 2) -> Pose:
    """The standing figure's right leg kicked out 90 degrees about its hip joint."""
    targets = PERSON_CONTROLS.copy()
    targets[PERSON_RIGHT_LEG] = turn(PERSON_CONTROLS[PERSON_RIGHT_LEG], 0.75 + 1.45j, angle)
    return Pose(f"person's leg kicked {np.degrees(angle):.0f} deg", PERSON_OUTLINE, 0.1, PERSON_CONTROLS, targets)


def person_arm_raised(angle: float = np.pi / 2) -> Pose:
    """The standing figure's right arm raised 90 degrees about its shoulder's corner."""
    targets = PERSON_CONTROLS.copy()
    targets[PERSON_RIGHT_ARM] = turn(PERSON_CONTROLS[PERSON_RIGHT_ARM], PERSON_SHOULDER, angle)
    return Pose(f"person's arm raised {np.degrees(angle):.0f} deg", PERSON_OUTLINE, 0.1, PERSON_CONTROLS, targets)


POSES = (figure_arm, stretched_bar, mermaid_fin)
PERSON_POSES = (person_arm_pulled, person_kick)


def fd_singular_values(deform, z, h):
    """Singular values of the Jacobian by central differences of ``deform`` (one call)."""
    stencil = np.concatenate([z + h, z - h, z + 1j * h, z - 1j * h])
    f = deform(stencil).astype(np.complex128).reshape(4, z.size)
    fx, fy = (f[0] - f[1]) / (2 * h), (f[2] - f[3]) / (2 * h)
    J = np.stack([np.stack([fx.real, fy.real], -1), np.stack([fx.imag, fy.imag], -1)], -2)
    return np.linalg.svd(J, compute_uv=False)


def quality(pose: Pose, method: str):
    """Singular values over the area, pin error relative to the shape's size, solve seconds."""
    z = pose.points()
    points = np.concatenate([z, pose.controls])
    if method == "mls_rigid":
        h = 1e-4 * pose.size
        deformer = bind(method, None, np.concatenate([points, z + h, z - h, z + 1j * h, z - 1j * h]),
                        pose.controls, dtype=np.complex128)
        bound = time.perf_counter()
        moved = deformer.deform(pose.targets)
        solved = time.perf_counter()
        f = moved[points.size:].reshape(4, z.size)
        fx, fy = (f[0] - f[1]) / (2 * h), (f[2] - f[3]) / (2 * h)
        J = np.stack([np.stack([fx.real, fy.real], -1), np.stack([fx.imag, fy.imag], -1)], -2)
        singular = np.linalg.svd(J, compute_uv=False).ravel()
    else:
        deformer = bind(method, pose.cage, points, pose.controls)
        bound = time.perf_counter()
        moved = deformer.deform(pose.targets)
        solved = time.perf_counter()
        if method == "p2p":
            scale = np.abs(bind(method, pose.cage, z, pose.controls, derivative=True).deform(pose.targets))
            singular = np.concatenate([scale, scale])
        else:
            singular = deformer.singular_values()[:z.size].ravel()
    pins = np.abs(moved[z.size:z.size + pose.controls.size] - pose.targets).max() / pose.size
    return singular, pins, solved - bound


def quality_table() -> None:
    print(f"{'pose':<27} {'method':<10} {'in [0.85,1.2]':>13} {'5-95 %':>14} {'min-max':>14} "
          f"{'pin error':>10} {'solve':>9}")
    for make in POSES + (arm_pulled,) + PERSON_POSES:
        pose = make()
        for method in ("p2p", "p2p_rigid", "mls_rigid"):
            s, pins, seconds = quality(pose, method)
            inside = np.mean((s >= 0.85) & (s <= 1.2))
            lo, hi = np.percentile(s, [5, 95])
            print(f"{pose.name:<27} {method:<10} {inside:>12.0%} {lo:>6.2f}-{hi:<7.2f} "
                  f"{s.min():>6.2f}-{s.max():<7.2f} {pins:>9.2%} {seconds * 1e3:>6.1f} ms")


def drag_table(frames: int = 31, step: float = 0.02) -> None:
    """One empty dragged in a straight line, the others still, on what Add Cage gives (a 24-point
    cage), for two layouts of 6 empties: spread over the body (``controls_inside``) and on the
    limbs' ends with one on the body.  The first frame P2P Rigid holds back (does not reach)
    and how far its pins are from their targets at the end, in % of the shape's size."""
    cage = lady_cage(24)
    z = points_inside(cage, 4000)
    size = max(np.ptp(cage.real), np.ptp(cage.imag))
    layouts = {
        "over the body": (controls_inside(cage, 6), ((3, 1 + 1j), (4, -1), (5, 1 - 1j), (0, 1j))),
        "limb ends": (np.append(0.8 * cage[[5, 10, 0, 15, 19]], 0), ((0, 1j), (1, 1), (3, -1j), (5, 1j))),
    }
    print(f"{'empties':<14} {'dragged':>8} {'direction':>10} {'first held frame (drag)':>24} {'end pin error':>14}")
    for layout, (controls, drags) in layouts.items():
        probe = np.concatenate([controls, z])
        for j, direction in drags:
            deformer = bind("p2p_rigid", cage, probe, controls)
            first = None
            for f in range(frames):
                targets = controls.copy()
                targets[j] += direction / abs(direction) * step * f
                moved = deformer.deform(targets)
                if deformer.status.folded and first is None:
                    first = f
            held = "none" if first is None else f"{first} ({100 * step * first / size:.1f} %)"
            error = np.abs(moved[:controls.size] - targets).max() / size
            print(f"{layout:<14} {j:>8} {str(direction):>10} {held:>24} {100 * error:>13.1f}%")


def playback(deformer, controls, frames, amplitude=0.08, seed=0):
    """Median seconds per frame of a smooth animation: each control circles ``amplitude`` of the radius."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, controls.size)
    times, iterations, folded = [], [], 0
    for f in range(frames):
        targets = controls + amplitude * (np.exp(1j * (phase + 0.05 * f)) - np.exp(1j * phase))
        start = time.perf_counter()
        deformer.deform(targets)
        times.append(time.perf_counter() - start)
        status = getattr(deformer, "status", None)
        if status is not None:
            iterations.append(status.iterations)
            folded += status.folded
    return statistics.median(times), min(times), iterations, folded


def dense_check(deformer):
    """The same deformer with the fold certificate off: every frame checks every vertex with
    the products by C' (the frame before the certificate), for a baseline in the same run."""
    engine = deformer.engine
    engine._certified = lambda start, end: np.zeros(np.count_nonzero(engine._checked), bool)
    return deformer


def speed_table(quick: bool, amplitude: float) -> None:
    repeat = 3 if quick else 5
    frames = 60 if quick else 200
    print("(medians; 'best' is the fastest frame, closer to an idle machine's figure)")
    print(f"{'size':<28} {'what':<28} {'rigid':>9} {'p2p':>9} {'ratio':>7} {'target':>9}")
    for n, m, p, target in ((272, 12000, 26, 5e-3), (24, 4000, 6, 1.5e-3)):
        cage = lady_cage(n)
        z = points_inside(cage, m)
        controls = controls_inside(cage, p)
        label = f"{m} x {n}, p={p}"
        p2p_bind = median_seconds(lambda: bind("p2p", cage, z, controls), repeat)
        rigid_bind = median_seconds(lambda: bind("p2p_rigid", cage, z, controls), repeat)
        print(f"{label:<28} {'bind':<28} {rigid_bind * 1e3:>6.1f} ms {p2p_bind * 1e3:>6.1f} ms "
              f"{rigid_bind / p2p_bind:>6.2f}x {'<= 2x':>9}")
        p2p = bind("p2p", cage, z, controls)
        p2p_frame, p2p_best, _, _ = playback(p2p, controls, frames, amplitude)
        # Default Smoothness folds this playback at 12000 x 272 (the back-off then holds the
        # shape still, the fold check runs densely): also timed with a smoother setting.
        for smoothness in (None, 1e-3):
            params = {} if smoothness is None else {"smoothness": smoothness}
            for what, make in (("frame", lambda: bind("p2p_rigid", cage, z, controls, **params)),
                               ("frame, dense fold check", lambda: dense_check(
                                   bind("p2p_rigid", cage, z, controls, **params)))):
                rigid = make()
                rigid_frame, rigid_best, iterations, folded = playback(rigid, controls, frames, amplitude)
                name = what + ("" if smoothness is None else f", smooth {smoothness:g}")
                print(f"{label:<28} {name:<28} {rigid_frame * 1e3:>6.2f} ms {p2p_frame * 1e3:>6.3f} ms "
                      f"{rigid_frame / p2p_frame:>6.0f}x {target * 1e3:>6.1f} ms   best {rigid_best * 1e3:.2f} ms, "
                      f"iterations median {statistics.median(iterations):.0f} max {max(iterations)}, "
                      f"backed off {folded}/{frames}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and frames")
    parser.add_argument("--amplitude", type=float, default=0.08,
                        help="each control circles this fraction of the radius (at 0.08 most frames of this playback back off from a fold)")
    args = parser.parse_args()
    speed_table(args.quick, args.amplitude)
    print()
    quality_table()
    print()
    drag_table()


if __name__ == "__main__":
    main()
