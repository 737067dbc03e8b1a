"""The result file set: ``<stem>.xdmf`` + ``<stem>.h5`` (docs/outputs.md).

An XDMF 3 temporal collection written through meshio (ParaView, VisIt and meshio open
it): the reference mesh once, then per step (load step or output time) the nodal fields —
displacement, potential, the derived fields of physics/derived.py. The HDF5 file also
holds, under ``/piezoancf``, what :class:`~piezoancf.io.results.Result` needs to come back
without the solver: the scene, per step the label (t or load factor), the full state
vector and the multipliers, where the nodal position and potential coordinates sit in the
state (``index/``), the histories and the statistics (JSON metadata).

Both files are written into a temporary folder next to the target and renamed into place
(the HDF5 first), so a reader never sees half a file set.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SceneError
from ..fem.mesh import PlateMesh
from ..physics import derived
from ..scene.schema import Scene
from .output import json_default, os_error

FORMAT = "piezoancf-result-2"
GROUP = "piezoancf"

#: the unit of each nodal field of the XDMF file (a layer's ``<name>_<layer>`` as ``<name>``)
UNITS = {
    "displacement": "m", "potential": "V", "membrane_strain": "1", "curvature": "1/m",
    "membrane_force": "N/m", "bending_moment": "N m/m", "electric_field": "V/m",
    "electric_displacement": "C/m²", "charge_density": "C/m²",
}


def unit_of(name: str) -> str:
    """The unit of a result field (``electric_field_<layer>`` as ``electric_field``)."""
    for base, unit in UNITS.items():
        if name == base or name.startswith(base + "_"):
            return unit
    return ""


@dataclass
class Frame:
    """One step: its label, the state vector, the multipliers, the nodal position
    coordinates (n_nodes, 9: r, r_x, r_y) and each layer's (φ, φ_x, φ_y) (n_nodes, 3)."""

    label: float
    state: np.ndarray
    multipliers: np.ndarray
    q: np.ndarray
    phis: dict[str, np.ndarray]


def point_fields(mesh: PlateMesh, law: derived.SectionLaw, frame: Frame) -> dict[str, np.ndarray]:
    """The nodal fields of one step as written to the XDMF file."""
    r = frame.q[:, :3]
    r0 = mesh.reference_coordinates()[:, :3]
    names = list(frame.phis)
    out: dict[str, np.ndarray] = {
        "displacement": r - r0,
        "potential": frame.phis[names[0]][:, 0] if names else np.zeros(mesh.n_nodes)}
    if len(names) > 1:
        for name in names:
            out[f"potential_{name}"] = frame.phis[name][:, 0]
    out.update(derived.nodal_fields(mesh, law, frame.q, frame.phis))
    return out


def stem_of(path: Path) -> Path:
    """``x``, ``x.h5`` or ``x.xdmf`` -> ``x`` (the file set's common stem)."""
    return path.with_suffix("") if path.suffix in (".h5", ".xdmf") else path


def write(path: Path, scene: Scene, frames: Iterable[Frame], meta: dict[str, Any],
          histories: dict[str, np.ndarray], index: dict[str, np.ndarray]) -> Path:
    """Write the file set ``<stem>.xdmf`` + ``<stem>.h5``; returns the .h5 path.
    ``frames`` is read once, one at a time (a long run's steps need not fit in memory).
    ``index``: where each frame's q ("q") and layer potentials ("phi_<i>", bottom to top)
    sit in its state vector (the HDF5 file keeps the states and these maps only)."""
    import h5py

    stem = stem_of(Path(path))
    target_h5, target_xdmf = stem.with_suffix(".h5"), stem.with_suffix(".xdmf")
    tmp = stem.parent / f".{stem.name}.{os.getpid()}.tmp"
    mesh = PlateMesh.from_plate(scene.plate)
    law = derived.section_law(scene)
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        xdmf = tmp / target_xdmf.name
        with _TimeSeriesWriter(xdmf) as series:
            series.write_points_cells(mesh.reference_coordinates()[:, :3],
                                      [("quad", mesh.elements)])
            store = _Store(series.h5_file.create_group(GROUP))
            layers: list[str] = []
            for k, frame in enumerate(frames):
                if k == 0:
                    layers = list(frame.phis)
                series.write_data(frame.label, point_data=point_fields(mesh, law, frame))
                store.add({"label": np.array(frame.label, dtype=float),
                           "state": frame.state, "multipliers": frame.multipliers})
            store.flush()
            for key, value in index.items():
                store.group.create_dataset(f"index/{key}", data=np.asarray(value, dtype=np.int64))
            for key, values in histories.items():
                store.group.create_dataset(key, data=np.asarray(values))
            store.group.attrs["meta"] = json.dumps({**meta, "format": FORMAT, "layers": layers},
                                             default=json_default)
        with h5py.File(tmp / target_h5.name, "r") as check:  # written whole before it moves
            check[GROUP].attrs["meta"]  # noqa: B018
        os.replace(tmp / target_h5.name, target_h5)
        os.replace(xdmf, target_xdmf)
    except OSError as exc:
        raise os_error(target_h5, exc) from exc
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
    return target_h5


class _Store:
    """Per-step arrays appended along a first, growing axis, written in blocks (a write
    per step and array costs more than the step's numbers)."""

    BLOCK = 128

    def __init__(self, group: Any) -> None:
        self.group = group
        self.pending: dict[str, list[np.ndarray]] = {}

    def add(self, arrays: dict[str, np.ndarray]) -> None:
        for name, value in arrays.items():
            self.pending.setdefault(name, []).append(np.asarray(value, dtype=float))
        if len(next(iter(self.pending.values()))) >= self.BLOCK:
            self.flush()

    def flush(self) -> None:
        for name, values in self.pending.items():
            if not values:
                continue
            block = np.stack(values)
            if name not in self.group:  # shuffle + gzip: a smooth history packs well
                chunked = {"chunks": (self.BLOCK,) + block.shape[1:], "shuffle": True,
                           "compression": "gzip", "compression_opts": 4} if block[0].size \
                    else {}
                self.group.create_dataset(name, data=block, maxshape=(None,) + block.shape[1:],
                                          **chunked)
            else:
                data = self.group[name]
                data.resize(data.shape[0] + len(block), axis=0)
                data[-len(block):] = block
            values.clear()


def read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(metadata, arrays) of a result file set (its .h5, .xdmf, or the stem)."""
    import h5py

    path = Path(path)
    h5 = path.with_suffix(".h5") if path.suffix in ("", ".xdmf") else path
    with h5py.File(h5, "r") as fh:
        if GROUP not in fh or "meta" not in fh[GROUP].attrs:
            raise SceneError(str(path), "not a piezoancf result file (no /piezoancf group)",
                             "a run's results.h5 or a file set written by Result.save")
        meta = json.loads(fh[GROUP].attrs["meta"])
        arrays: dict[str, np.ndarray] = {}
        fh[GROUP].visititems(lambda key, item: arrays.__setitem__(key, np.array(item))
                             if isinstance(item, h5py.Dataset) else None)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise SceneError(str(path), "not a piezoancf result file of this version (format "
                         f"{meta.get('format') if isinstance(meta, dict) else '?'})",
                         f"format {FORMAT}")
    return meta, arrays


def _TimeSeriesWriter(path: Path) -> Any:  # noqa: N802 (a class made on first use)
    """meshio's XDMF time-series writer with its HDF5 file next to the XDMF file (meshio
    5.3 puts it in the working directory) and each array written through h5py's low-level
    calls (the high-level ones take about 3 times as long per small array, and a run writes
    one per field and step)."""
    import h5py
    from meshio.xdmf import TimeSeriesWriter

    class Writer(TimeSeriesWriter):  # type: ignore[misc]
        def __enter__(self) -> Any:
            self.h5_filename = str(Path(self.filename).with_suffix(".h5"))
            self.h5_file = h5py.File(self.h5_filename, "w")
            return self

        def numpy_to_xml_string(self, data: np.ndarray) -> str:
            name = f"data{self.data_counter}"
            self.data_counter += 1
            data = np.ascontiguousarray(data)
            dataset = h5py.h5d.create(self.h5_file.id, name.encode(),
                                      h5py.h5t.py_create(data.dtype),
                                      h5py.h5s.create_simple(data.shape))
            dataset.write(h5py.h5s.ALL, h5py.h5s.ALL, data)
            return os.path.basename(self.h5_filename) + ":/" + name

    return Writer(path)
