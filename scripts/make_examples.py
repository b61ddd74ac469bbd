"""Write the bundled example files (data/examples/, see its README.md) from lbmsk's own model.

    python scripts/make_examples.py [--out data/examples]

Every file is computed by lbmsk.examples (the squat, its ground reactions and markers, a simulated
leg swing, a weights file); nothing is copied from elsewhere. tests/package/test_bundled_examples.py
regenerates them and compares, so run this after changing lbmsk.examples or the model.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk.examples import write_examples


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "data" / "examples",
                        help="folder to write (default: the repository's data/examples)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for path in write_examples(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
