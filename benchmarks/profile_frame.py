"""Where one frame's handler time goes: each step of ``evaluate.update`` timed alone, in microseconds.

    .venv/bin/python benchmarks/profile_frame.py [--method P2P] [--planes 1] [--repeat 300]

The scene is ``bench_frames``' (4096-vertex planes, a 24-point cage, 6
control empties in one Controls collection).  ``_replay`` is what a drag of
the empties runs (the plan of the last full update, see ``evaluate.Plan``);
the rows under ``_update`` are the full update's steps.  Each row calls one step the
way the handler does, on the first plane, as often as ``--repeat`` says, and
prints the median microseconds per call (median of 7 rounds).  "first plane
of a pass" rows open a new pass each call, as a frame with one plane does
(every shared read is a miss); "next plane" rows run inside one pass, as the
2nd to 20th plane of a layered character do (shared reads are hits).  The
last rows are whole frames: the handler's update of every plane, and
Blender's evaluation after the inputs moved.  The steps overlap (a parent
row includes its children), so read them as a tree, not a sum.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import bench_frames  # noqa: E402  (chooses Blender's user folder before bpy)

import bpy  # noqa: E402


def steps(ext, obj, depsgraph) -> dict:
    """name -> (callable, whether each call opens a pass of its own)."""
    evaluate, inputs, scene_io = ext.evaluate, ext.frame_inputs, ext.scene_io
    settings, mesh = obj.complex_deform, obj.data
    item, data = evaluate._rest_for(obj, settings)
    with inputs.shared_reads(depsgraph):
        key, targets, derivatives, to_local = evaluate._frame_state(obj, settings, item, depsgraph)[:4]
    deformer = ext.runtime.deformer(item, key, None)
    moved = deformer.deform(targets, derivatives)
    positions = evaluate._mesh_local(item, to_local, moved)
    empties = evaluate._bound_empties(settings, item) if data.controls.size else None
    frame_inverse = evaluate._frame_now(settings, data, depsgraph)[1]
    image = evaluate._mesh_image(item, key, to_local, to_local.tobytes(), deformer, build=True)

    def whole_update():
        item.forget_last_write()
        evaluate._update(obj, depsgraph)

    plan = item.plan

    def whole_replay():
        item.signature, item.plan = None, plan  # (the last full update above made the plan again)
        evaluate._replay(obj, depsgraph)

    return {
        "open and close a pass": (lambda: None, True),
        "_update, whole (first plane of a pass)": (whole_update, True),
        "_update, whole (next plane)": (whole_update, False),
        "_replay, whole: a drag of the inputs (first plane of a pass)": (whole_replay, True),
        "_replay, whole (next plane)": (whole_replay, False),
        "  guards: Edit Mode, library, shared mesh, vertex count": (lambda: (
            obj.mode, ext.guards.linked_problem(obj), evaluate._shared_mesh_problem(obj), len(mesh.vertices)), False),
        "  the mesh equals the last write (outside-change check)": (lambda: scene_io.shows(mesh, item.written), False),
        "  _frame_state (first plane of a pass)": (
            lambda: evaluate._frame_state(obj, settings, item, depsgraph), True),
        "  _frame_state (next plane)": (lambda: evaluate._frame_state(obj, settings, item, depsgraph), False),
        "    method spec + settings key (next plane)": (lambda: evaluate.settings_key(
            settings, empties, inputs.method_spec(settings)), False),
        "    bound empties + membership (first plane)": (lambda: evaluate._bound_empties(settings, item), True),
        "    binding frame (first plane)": (lambda: evaluate._frame_now(settings, data, depsgraph), True),
        "    targets: empties' matrices, in frame (first plane)": (lambda: evaluate._targets(
            settings, data, depsgraph, frame_inverse, empties, None), True),
        "      the empties, in frame (first plane)": (lambda: inputs.control_inputs(inputs.control_inputs_key(
            empties.key[1], frame_inverse, None, data.axes), empties, depsgraph, frame_inverse, data.axes), True),
        "      the cage's world matrix (first plane)": (lambda: inputs.matrix_world(settings.cage, depsgraph), True),
        "      rest.bound_empties": (lambda: ext.rest.bound_empties(settings, data.control_names, None), False),
        "      the Controls collection's empties (first plane)": (
            lambda: inputs.control_empties(settings.controls), True),
        "    the plane's matrix -> to_local (first plane)": (lambda: inputs.to_local(
            inputs.matrix_world(obj, depsgraph), data.frame), True),
        "    Depth values (first plane)": (lambda: evaluate._control_depths(settings, item), True),
        "  deform: check inputs + product": (lambda: deformer.deform(targets * (1 + 1e-9), derivatives), False),
        "  to mesh space (float32; a flat plane: added onto x, y)": (lambda: evaluate._mesh_local(item, to_local, moved), False),
        "  mesh image: the product straight to positions": (lambda: image.positions(image.reference * (1 + 1e-9)),
                                                             False),
        "  write positions": (lambda: scene_io.write_positions(mesh, positions, data.keys, data.positions,
                                                               data.positions), False),
    }


def median_microseconds(call, own_pass, inputs, depsgraph, repeat) -> float:
    def timed():
        if own_pass:
            with inputs.shared_reads(depsgraph):
                call()
        else:
            call()
    with inputs.shared_reads(depsgraph):  # "next plane" rows: one pass, its reads made once
        timed()
        rounds = [min(timeit.repeat(timed, number=max(1, repeat // 7), repeat=1)) / max(1, repeat // 7)
                  for _ in range(7)]
    return 1e6 * statistics.median(rounds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="P2P")
    parser.add_argument("--planes", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=300)
    args = parser.parse_args()
    module = bench_frames.blender_env.install_extension()
    ext = type("Blender", (), {name: importlib.import_module(f"{module.__name__}.blender.{name}")
                               for name in ("evaluate", "frame_inputs", "scene_io", "guards", "rest", "runtime")})
    case = bench_frames.Case("profile", args.method, 4096, 24, controls=6, planes=args.planes)
    move_ours, _move_prism = bench_frames.build(case)
    for step in range(3):
        move_ours(step, True)
        bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    obj = bpy.data.objects["Plane00"]
    print(f"Blender {bpy.app.version_string}, {module.__name__}: {args.method}, {args.planes} plane(s) of 4096 "
          f"vertices, 24-point cage, 6 empties; median us per call")
    for name, (call, own_pass) in steps(ext, obj, depsgraph).items():
        print(f"{median_microseconds(call, own_pass, ext.frame_inputs, depsgraph, args.repeat):10.1f}  {name}",
              flush=True)

    def handler_all_planes():
        for plane in bpy.data.objects:
            if plane.name.startswith("Plane"):
                entry = ext.runtime.entry(plane.name, plane.complex_deform["cd_bind_id"])
                entry.forget_last_write()
                entry.written = None  # the steps above wrote positions of their own: take the mesh as it is
        ext.evaluate.update_scene(depsgraph, None)

    print(f"{median_microseconds(handler_all_planes, False, ext.frame_inputs, depsgraph, args.repeat // 10):10.1f}"
          f"  the handler's update of all {args.planes} plane(s) (update_scene)")
    frames = []
    for step in range(40):
        move_ours(step, True)
        frames.append(bench_frames.timed_update())
    print(f"{1e6 * statistics.median(frames):10.1f}  a whole frame: the inputs moved, Blender evaluates, "
          "our handler writes (view_layer.update)")
    problem = obj.complex_deform.last_error
    assert not problem, problem  # a paused plane would time nothing


if __name__ == "__main__":
    main()
    bench_frames.blender_env.leave()
