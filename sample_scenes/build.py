"""Build the sample .blend files headlessly with the installed extension.

    python sample_scenes/build.py --out out/scenes            # all scenes
    python sample_scenes/build.py --out out/scenes bird lady  # some of them

Each scene is built from nothing (shapes, textures, keyframes all procedural),
bound with the extension installed from a freshly built zip, given a camera
and Cycles settings, and saved with its texture packed.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NAMES = ("giraffe", "bird", "candle", "figure", "lady")


def build_scene(name: str) -> list:
    """Build scene ``name`` into a new empty scene; returns its bound copies."""
    from sample_scenes import common

    module = importlib.import_module(f"sample_scenes.{name}")
    common.reset()
    copies = module.build()
    common.set_up_render(copies)
    return copies


def prepare() -> None:
    """The repository importable, a private Blender user folder, the extension installed."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from tools import blender_env

    blender_env.use_private_user_folder()
    blender_env.install_extension()


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "scenes", help="folder for the .blend files")
    parser.add_argument("names", nargs="*", metavar="name",
                        help=f"scenes to build (default: all of {', '.join(NAMES)})")
    args = parser.parse_args(argv)
    unknown = set(args.names) - set(NAMES)  # not argparse choices: Python 3.11 rejects an empty list then
    if unknown:
        parser.error(f"unknown scene(s) {', '.join(sorted(unknown))}; pick from {', '.join(NAMES)}")
    prepare()
    from sample_scenes import common

    written = []
    for name in args.names or NAMES:
        started = time.perf_counter()
        copies = build_scene(name)
        path = common.save(args.out / f"{name}.blend")
        vertices = sum(len(c.plane.data.vertices) for c in copies)
        print(f"{path}: {len(copies)} plane(s), {vertices} vertices, "
              f"{time.perf_counter() - started:.1f} s")
        written.append(path)
    return written


if __name__ == "__main__":
    main()
    from tools import blender_env
    blender_env.leave()  # the exit status is ours on Blender 4.2/4.3 too
