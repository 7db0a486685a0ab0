"""Regenerates every peer cross-check JSON file.

    python tools/peers/generate.py [--root DIR] [--only lti,acoustics,...]

writes crates/<crate>/tests/peers/*.json under DIR (default: the repository root). `.ci/peers`
runs it into a temporary directory with the pinned requirements and fails if any committed
file differs.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

GENERATORS = ["lti", "estimation", "acoustics", "kinematics", "turbulence"]


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", default=os.path.normpath(os.path.join(here, "..", "..")))
    parser.add_argument("--only", default=",".join(GENERATORS))
    args = parser.parse_args()
    for name in args.only.split(","):
        if name not in GENERATORS:
            parser.error(f"unknown generator {name!r}; accepted: {', '.join(GENERATORS)}")
        module = __import__(f"gen_{name}")
        module.generate(args.root)


if __name__ == "__main__":
    main()
