"""Make the figures of docs/gallery.md: run every packaged scene, keep the figures it draws.

    python -m piezoancf.tools.gallery --out docs/gallery      # (make gallery) about ten minutes

Each scene runs as ``piezoancf run`` runs it, with its figures switched on; a scene that
is meant to fail (``hard-free-plate``) is reported with its one-line message. The PNGs are
stored with a 256-colour palette, which keeps the whole gallery well under 2 MB.
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sys
import tempfile
from pathlib import Path

from ..errors import PiezoError
from ..scene.schema import load_scene_file, packaged_scenes

log = logging.getLogger("piezoancf.gallery")

#: the figures a run may draw, in the order the gallery shows them
FIGURES = ("contours.png", "shapes.png", "probes.png", "terminals.png", "energy.png", "bode.png",
           "modes/short_01.png", "modes/short_02.png")


def compact_png(source: Path, dest: Path) -> None:
    """``source`` as a palette PNG at ``dest`` (about a third of the size, same look)."""
    from PIL import Image

    with Image.open(source) as image:
        image.convert("RGB").quantize(colors=256).save(dest, optimize=True)


def make_gallery(out: Path, names: list[str] | None = None) -> dict[str, list[Path] | str]:
    """Run the packaged scenes ``names`` (all by default); their figures go to ``out`` as
    ``<scene>-<figure>.png``. Returns each scene's figures, or its error message."""
    from ..io.run import run_scene

    out.mkdir(parents=True, exist_ok=True)
    done: dict[str, list[Path] | str] = {}
    for name in names or list(packaged_scenes()):
        scene = load_scene_file(name, ["output.plots=true"])
        with tempfile.TemporaryDirectory() as tmp:
            try:
                run_scene(scene, Path(tmp) / name)
            except PiezoError as exc:
                done[name] = str(exc)
                log.warning("%s: %s", name, exc)
                continue
            figures = []
            for figure in FIGURES:
                source = Path(tmp) / name / figure
                if source.exists():
                    dest = out / f"{name}-{figure.replace('/', '-')}"
                    compact_png(source, dest)
                    figures.append(dest)
            done[name] = figures
        print(f"{name}: " + ", ".join(p.name for p in figures))
    return done


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m piezoancf.tools.gallery",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/gallery"))
    parser.add_argument("scenes", nargs="*", help="packaged scene names (default: all)")
    args = parser.parse_args(argv)
    from ..cli import configure_logging

    configure_logging()
    if args.out.exists() and not args.scenes:  # no figure of a scene that is gone lingers
        shutil.rmtree(args.out)
    make_gallery(args.out, args.scenes or None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
