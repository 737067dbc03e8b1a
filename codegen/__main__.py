"""`python -m piezoancf.codegen [--check] [--out DIR]`: regenerate generated/."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .emit import render_all, stale_files, write

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "generated"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m piezoancf.codegen", description=__doc__)
    parser.add_argument("--check", action="store_true",
                        help="regenerate in memory and compare with the output folder")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument("--only", metavar="KERNELS",
                        help="comma-separated kernels to derive: a partial folder for tests "
                             "and experiments (never for generated/)")
    args = parser.parse_args(argv)
    only = None if args.only is None else [k for k in args.only.split(",") if k]
    if only is not None and args.out.resolve() == DEFAULT_OUT.resolve():
        parser.error("--only writes a partial catalog: give --out another folder")
    start = time.perf_counter()
    files = render_all(only)
    if args.check:
        stale = stale_files(files, args.out)
        if stale:
            print(f"{args.out} is stale against codegen/ ({', '.join(stale)}): run make codegen",
                  file=sys.stderr)
            return 1
        print(f"{args.out} is up to date ({len(files)} files)")
        return 0
    changed = write(files, args.out)
    elapsed = time.perf_counter() - start
    print(f"codegen: {len(files)} files, {len(changed)} changed "
          f"({', '.join(changed) or 'none'}) in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
