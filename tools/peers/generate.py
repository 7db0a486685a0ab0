"""Regenerates every peer cross-check JSON file.

    python tools/peers/generate.py [--root DIR] [--only lti,acoustics,...]

writes crates/<crate>/tests/peers/*.json under DIR (default: the repository root). `.ci/peers`
runs it into a temporary directory with the pinned requirements and fails if any committed
file differs.
"""

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

# Slowest first, so two workers finish together.
GENERATORS = ["turbulence", "lti", "estimation", "acoustics", "kinematics", "dynamics"]


def run(name, root):
    module = __import__(f"gen_{name}")
    module.generate(root)
    return name


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", default=os.path.normpath(os.path.join(here, "..", "..")))
    parser.add_argument("--only", default=",".join(GENERATORS))
    parser.add_argument("--jobs", type=int, default=2, help="generators run in parallel (default 2)")
    args = parser.parse_args()
    names = args.only.split(",")
    for name in names:
        if name not in GENERATORS:
            parser.error(f"unknown generator {name!r}; accepted: {', '.join(GENERATORS)}")
    # Each generator writes its own files from its own seeds: the order does not matter.
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for done in pool.map(run, names, [args.root] * len(names)):
            print(f"{done}: done", file=sys.stderr)


if __name__ == "__main__":
    main()
