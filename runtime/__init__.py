"""piezoancf: large-deformation ANCF thin plates with two-way piezoelectric coupling.

Build a model in Python (the same thing as a scene file, docs/scenes.md) and solve it::

    import piezoancf as pz
    from piezoancf import loads

    model = pz.Model(name="patch")
    plate = model.add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(6, 6), material=pz.PVDF)
    model.clamp(plate.node(0.0, 0.0))
    model.add_load(loads.SurfaceCharge(0.01))
    model.add_probe("A", 0.1, 0.1, quantities=("ux", "uy", "phi"))
    result = model.solve_static()

or load one: ``pz.load_scene("paper-4.1").solve_static()``.
"""

from __future__ import annotations

import logging

from .errors import PiezoError, SceneError, SolveError
from .io.results import Result
from .scene import materials
from .scene.materials import PVDF, Material
from .scene.model import Model, load_scene, loads

__version__ = "0.1.0"

# a library logs, the application decides where it goes (the command line: stderr)
logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "PVDF",
    "Material",
    "Model",
    "PiezoError",
    "Result",
    "SceneError",
    "SolveError",
    "__version__",
    "load_scene",
    "loads",
    "materials",
]
