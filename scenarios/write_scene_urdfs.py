"""Rewrite the scene's URDF files (kinpractice/robots/*.urdf) from the code's constants.

    python scenarios/write_scene_urdfs.py [--out DIR]

Run it after changing a shape constant; tests/test_robots_urdf.py fails while
the committed files differ from what this writes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kinpractice.robots import ROBOTS_DIR
from kinpractice.robots.generate import write_all


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Write the scene's URDF files from the code's constants.")
    parser.add_argument("--out", type=Path, default=ROBOTS_DIR, help="folder to write into (default: the package's)")
    args = parser.parse_args(argv)
    for path in write_all(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
