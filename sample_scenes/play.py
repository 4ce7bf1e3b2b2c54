"""The main job: build a sample scene, play its animation, render its frames and a comparison.

    python sample_scenes/play.py --out out [--scene figure]

Writes ``out/scenes/<scene>.blend``, ``out/frames/<scene>_0001.png`` ... (every frame,
rendered headlessly with Cycles on the CPU) and ``out/comparison.png`` (the scene's
most telling frame at a larger size: for ``figure``, P2P, P2P Rigid and MLS Rigid, left to right).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from sample_scenes import build  # noqa: E402  (after the path set-up)


def play(scene) -> list[float]:
    """Step through every frame as playback does; seconds per frame (the extension's handlers run)."""
    seconds = []
    for frame in range(scene.frame_start, scene.frame_end + 1):
        started = time.perf_counter()
        scene.frame_set(frame)
        seconds.append(time.perf_counter() - started)
    return seconds


def render_frames(scene, folder: Path, name: str) -> None:
    import bpy

    folder.mkdir(parents=True, exist_ok=True)
    scene.render.filepath = str(folder.resolve() / f"{name}_")
    bpy.ops.render.render(animation=True)


def render_still(scene, frame: int, path: Path, height: int, samples: int) -> Path:
    import bpy

    render = scene.render
    scale = height / render.resolution_y
    render.resolution_x, render.resolution_y = round(render.resolution_x * scale), height
    scene.cycles.samples = samples
    scene.frame_set(frame)
    render.filepath = str(path.resolve())
    bpy.ops.render.render(write_still=True)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=build.ROOT / "out")
    parser.add_argument("--scene", default="figure", choices=build.NAMES)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    build.prepare()
    import bpy

    from sample_scenes import common

    build.build_scene(args.scene)
    scene = bpy.context.scene
    blend = common.save(args.out / "scenes" / f"{args.scene}.blend")
    seconds = play(scene)
    print(f"played frames {scene.frame_start}-{scene.frame_end}: median "
          f"{sorted(seconds)[len(seconds) // 2] * 1e3:.1f} ms per frame (scene update with the deformation)")
    render_frames(scene, args.out / "frames", args.scene)
    show = importlib.import_module(f"sample_scenes.{args.scene}").SHOW_FRAME
    comparison = render_still(scene, show, args.out / "comparison.png", height=480, samples=8)
    print(f"wrote {blend}, {scene.frame_end - scene.frame_start + 1} frames in {args.out / 'frames'}, "
          f"{comparison} (frame {show}) in {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
    from tools import blender_env
    blender_env.leave()  # the exit status is ours on Blender 4.2/4.3 too
