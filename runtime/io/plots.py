"""PNG figures: contour plots over the plate, probe time histories, energy curves."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..fem.assembly import Problem
from ..fem.dofs import nodal_slots
from .output import nodal_fields


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid(problem: Problem, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodal values on the (nx+1) × (ny+1) grid of reference coordinates."""
    mesh = problem.mesh
    ij = mesh.grid_index
    grid = np.zeros((mesh.nx + 1, mesh.ny + 1))
    grid[ij[:, 0], ij[:, 1]] = values
    xs = np.linspace(0, mesh.length, mesh.nx + 1)
    ys = np.linspace(0, mesh.width, mesh.ny + 1)
    return xs, ys, grid


def contour_plots(problem: Problem, x: np.ndarray, out_dir: Path, title: str) -> list[Path]:
    """In-plane displacement magnitude and potential over the (deformed) plate."""
    plt = _pyplot()
    data = nodal_fields(problem, x)
    disp = data["displacement"]
    panels = [("in-plane displacement |u| (m)", np.hypot(disp[:, 0], disp[:, 1]), "viridis")]
    layers = [name for name in problem.layer_potentials(x) if f"potential_{name}" in data]
    if layers:
        panels += [(f"φ of layer {name} (V)", data[f"potential_{name}"], "coolwarm")
                   for name in layers]
    elif problem.electric:
        panels.append(("potential difference φ (V)", data["potential"], "coolwarm"))
    if np.abs(disp[:, 2]).max() > 0:
        panels.append(("out-of-plane displacement u_z (m)", disp[:, 2], "magma"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.3), squeeze=False)
    for ax, (label, values, cmap) in zip(axes[0], panels, strict=True):
        xs, ys, grid = _grid(problem, values)
        pos = np.zeros((2,) + grid.shape)
        for c in range(2):
            pos[c] = _grid(problem, data["position"][:, c] - problem.mesh.origin[c])[2]
        # a field uniform to the Newton tolerance (1e-10 of its size) is drawn uniform: its
        # round-off ripple would otherwise fill the colour scale (paper-4.1's potential)
        uniform = np.ptp(values) <= 1e-10 * max(np.abs(values).max(), 1e-300)
        if uniform:  # one colour, the value in the title, no colour bar
            mean = float(np.mean(values))
            half = 1e-3 * max(abs(mean), 1e-300)
            ax.contourf(pos[0], pos[1], np.full_like(grid, mean), levels=[mean - half, mean + half],
                        cmap=cmap)
        else:
            cs = ax.contourf(pos[0], pos[1], grid, levels=20, cmap=cmap)
            fig.colorbar(cs, ax=ax, label=label)
        ax.plot(pos[0], pos[1], color="k", lw=0.3)
        ax.plot(pos[0].T, pos[1].T, color="k", lw=0.3)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        name, unit = label.split(" (")
        ax.set_title(f"{name} = {np.mean(values):.6g} {unit[:-1]} (uniform)" if uniform else name)
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(out_dir) / "contours.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def history_plots(t: list[float], probes: list[dict], energy: dict[str, list[float]] | None,
                  out_dir: Path, title: str) -> list[Path]:
    """Probe time histories (one panel per quantity) and, if given, the energy curves."""
    plt = _pyplot()
    paths = []
    if probes:
        quantities = sorted({q for p in probes[0].values() for q in p})
        fig, axes = plt.subplots(len(quantities), 1, figsize=(7, 2.4 * len(quantities)),
                                 sharex=True, squeeze=False)
        for ax, quantity in zip(axes[:, 0], quantities, strict=True):
            for name in probes[0]:
                if quantity in probes[0][name]:
                    ax.plot(t, [p[name][quantity] for p in probes], label=name)
            ax.set_ylabel(quantity + (" (V)" if quantity == "phi" else " (m)"))
            ax.legend(loc="upper right")
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t (s)")
        fig.suptitle(title)
        fig.tight_layout()
        path = Path(out_dir) / "probes.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    if energy:
        fig, ax = plt.subplots(figsize=(7, 4))
        for key in ("kinetic", "gravity", "elastic", "electric", "dissipated", "total"):
            if key in energy:
                ax.plot(t, energy[key], label=key, lw=2 if key == "total" else 1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("energy (J)")
        ax.legend()
        ax.grid(alpha=0.3)
        ax.set_title(title + ": energy")
        fig.tight_layout()
        path = Path(out_dir) / "energy.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def terminal_plot(terminals: dict[str, Any], out_dir: Path, title: str) -> list[Path]:
    """V(t) and the delivered power P(t) = V·I of every terminal (``terminals.png``), the
    mean power over the last whole periods in the legend."""
    plt = _pyplot()
    t = terminals["t"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 4.8), sharex=True)
    for name, values in terminals.items():
        if name == "t":
            continue
        top.plot(t, values["V"], label=name)
        bottom.plot(t, values["power"],
                    label=f"{name} (mean {values['mean_power']:.4g} W)")
    top.set_ylabel("V (V)")
    bottom.set_ylabel("P = V·I (W)")
    bottom.set_xlabel("t (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(title + ": terminals")
    fig.tight_layout()
    path = Path(out_dir) / "terminals.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def shape_plot(problem: Problem, states: list[tuple[float, np.ndarray]], out_dir: Path,
               title: str) -> list[Path]:
    """Side view (x–z) of the plate's centre line at every load step, coloured by the load
    factor: a curling strip's shapes in one figure."""
    plt = _pyplot()
    mesh = problem.mesh
    middle = np.argmin(np.abs(np.linspace(0, mesh.width, mesh.ny + 1) - mesh.width / 2))
    line = np.flatnonzero(mesh.grid_index[:, 1] == middle)
    line = line[np.argsort(mesh.grid_index[line, 0])]
    fig, ax = plt.subplots(figsize=(6.5, 5))
    cmap = plt.get_cmap("viridis")
    for factor, x in states:
        q, _ = problem.nodal(x)
        ax.plot(q[line, 0], q[line, 2], color=cmap(factor), lw=1.2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.grid(alpha=0.3)
    bar = fig.colorbar(plt.cm.ScalarMappable(cmap=cmap), ax=ax)
    bar.set_label("load factor")
    ax.set_title(f"{title}: centre line at each load step")
    fig.tight_layout()
    path = Path(out_dir) / "shapes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def mode_plot(problem: Problem, shape: np.ndarray, title: str, path: Path) -> Path:
    """One mode shape over the reference plate: its largest displacement component (u_z for
    a bending mode, |u| in the plane otherwise) and, when it has one, its potential."""
    plt = _pyplot()
    q, e = problem.nodal(shape)
    disp = nodal_slots(q)[0]
    out_of_plane = np.abs(disp[:, 2]).max() >= np.hypot(disp[:, 0], disp[:, 1]).max()
    panels = [("u_z", disp[:, 2], "coolwarm") if out_of_plane else
              ("in-plane |u|", np.hypot(disp[:, 0], disp[:, 1]), "viridis")]
    # the potential an uncoupled (bending) mode carries is round-off: drawn only when it is
    # above 1e-6 of what a strain of the mode's size (|u|/L) induces
    size = max(problem.mesh.length, problem.mesh.width)
    strain = float(np.linalg.norm(disp, axis=1).max()) / size
    if e is not None and np.abs(e[:, 0]).max() > 1e-6 * problem.potential_per_strain * strain:
        panels.append(("potential φ", e[:, 0], "coolwarm"))
    # Gouraud-shaded meshes instead of contours, no layout engine: a run draws many of these
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.0), squeeze=False)
    for ax, (label, values, cmap) in zip(axes[0], panels, strict=True):
        xs, ys, grid = _grid(problem, values)
        mesh = ax.pcolormesh(xs, ys, grid.T, shading="gouraud", cmap=cmap)
        fig.colorbar(mesh, ax=ax)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{label} (arbitrary scale)")
    fig.suptitle(title)
    fig.subplots_adjust(top=0.84, wspace=0.35)
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)
    return path


def bode_plot(frequencies: np.ndarray, probes: dict[str, dict[str, np.ndarray]], out_dir: Path,
              title: str, terminals: dict[str, np.ndarray] | None = None,
              power: dict[str, np.ndarray] | None = None) -> Path | None:
    """Amplitude (log) and phase (degrees) of each probe quantity and each terminal's
    voltage (those not held at 0) over frequency; with resistors, a third panel with the
    mean power into them."""
    curves = [(f"{name}.{q}", v) for name, values in probes.items() for q, v in values.items()]
    curves += [(f"terminal {name} V", v) for name, v in (terminals or {}).items()
               if np.any(np.abs(v) > 0)]
    if not curves:
        return None
    plt = _pyplot()
    rows = 3 if power else 2
    fig, axes = plt.subplots(rows, 1, figsize=(7, 3 * rows), sharex=True)
    amp, phase = axes[0], axes[1]
    for label, values in curves:
        amp.semilogy(frequencies, np.abs(values), label=label, marker="." if
                     len(frequencies) < 30 else None)
        phase.plot(frequencies, np.degrees(np.angle(values)), label=label)
    amp.set_ylabel("amplitude (m or V)")
    phase.set_ylabel("phase (degrees)")
    if power:
        for name, watts in power.items():
            axes[2].semilogy(frequencies, watts, label=f"into the resistors from {name}")
        axes[2].set_ylabel("mean power (W)")
        axes[2].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("f (Hz)")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    amp.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(out_dir) / "bode.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: component names of the vector fields, for titles
COMPONENTS = {"displacement": ("u_x", "u_y", "u_z"), "position": ("x", "y", "z"),
              "membrane_strain": ("ε_xx", "ε_yy", "γ_xy"),
              "curvature": ("κ_xx", "κ_yy", "2κ_xy"),
              "membrane_force": ("N_xx", "N_yy", "N_xy"),
              "bending_moment": ("M_xx", "M_yy", "M_xy")}


def deformed_plot(result, path: Path, field: str, component: int | None, step: int,
                  scale: float | None) -> Path:
    """One step of ``result`` in 3-D: the deformed plate (displacement × ``scale``) coloured
    by ``field`` (a vector's component, or its magnitude), evaluated inside the elements
    on a grid finer than the mesh, with a colour bar in the field's unit."""
    from ..errors import SceneError
    from .resultfile import unit_of
    from .results import QUANTITIES

    base, layer = field, None
    if base not in QUANTITIES:
        for name in QUANTITIES:
            if field.startswith(name + "_") and QUANTITIES[name] == 0:
                base, layer = name, field[len(name) + 1:]
    if base not in QUANTITIES:
        raise SceneError("field", f"cannot plot {field!r}", ", ".join(result.fields()))
    mesh = result.mesh
    per = max(1, min(4, 80 // max(mesh.nx, mesh.ny)))
    xs = np.linspace(0.0, mesh.length, mesh.nx * per + 1)
    ys = np.linspace(0.0, mesh.width, mesh.ny * per + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    values = result.evaluate(base, gx, gy, step, layer)
    names = COMPONENTS.get(base)
    if values.ndim == 3:
        if component is None:
            values, label = np.linalg.norm(values, axis=2), f"|{base}|"
        else:
            if not 0 <= component < 3:
                raise SceneError("component", f"{component} is not a component", "0, 1 or 2")
            values, label = values[..., component], f"{names[component] if names else base}"
    else:
        label = field
    u = result.evaluate("displacement", gx, gy, step)
    size = max(mesh.length, mesh.width)
    biggest = float(np.max(np.linalg.norm(u, axis=2)))
    if scale is None:
        scale = max(1.0, 0.1 * size / biggest) if biggest > 0 else 1.0
    r0 = np.stack([gx + mesh.origin[0], gy + mesh.origin[1], np.full_like(gx, mesh.origin[2])],
                  axis=2)
    r = r0 + scale * u
    plt = _pyplot()
    from matplotlib import cm, colors

    lo, hi = float(values.min()), float(values.max())
    if hi - lo <= 1e-10 * max(abs(lo), abs(hi), 1e-300):  # uniform: a visible colour range
        lo, hi = lo - 1e-3 * abs(lo) - 1e-300, hi + 1e-3 * abs(hi) + 1e-300
    norm = colors.Normalize(lo, hi)
    cmap = plt.get_cmap("viridis")
    fig = plt.figure(figsize=(7.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(r[..., 0], r[..., 1], r[..., 2], facecolors=cmap(norm(values)),
                    rstride=1, cstride=1, linewidth=0, antialiased=False, shade=False)
    for k in range(0, gx.shape[0], per):  # the element edges
        ax.plot(r[k, :, 0], r[k, :, 1], r[k, :, 2], color="k", lw=0.3)
    for k in range(0, gx.shape[1], per):
        ax.plot(r[:, k, 0], r[:, k, 1], r[:, k, 2], color="k", lw=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    span = np.ptp(r.reshape(-1, 3), axis=0)
    ax.set_box_aspect(np.maximum(span, 0.05 * span.max()))
    ax.locator_params(nbins=4)  # a thin strip's short side has room for few ticks
    if span[2] <= 1e-9 * span.max():  # flat: no z scale to read
        ax.set_zticks([])
    unit = unit_of(base)
    bar = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.7, pad=0.1)
    bar.set_label(f"{label} ({unit})" if unit and unit != "1" else label)
    which = f"{result.label} = {result.labels[step]:.6g}" if result.label != "state" else ""
    magnified = f", displacement × {scale:.3g}" if scale != 1.0 else ""
    ax.set_title(f"{result.scene.name}: {label}\n{which}{magnified}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
