"""Electrodes, conductors and the circuit elements that hold them (FORMULATION §14).

An ``[[electrode]]`` covers a region of one or more faces of the stack (faces 0 = the
bottom of the stack … N = its top; a plate of one ``[material]`` has faces 0 and 1). Every
electrode is a conductor with one potential P, a global unknown; electrodes that touch
(share a node on a face) are one conductor. Where both faces of a piezoelectric layer k are
covered, its potential difference is the conductors' difference, ``φ_k = P_top − P_bottom``
with ``φ_k,x = φ_k,y = 0``: a master–slave tie (``constraints.Tie``), eliminated, not
penalised. Where a face is bare the layer's potential stays the paper's field.

A conductor is held by a ``[[circuit]]`` element (``ground``: P = 0; ``voltage``: P = V
against ground) or is a free unknown: floating (its charge ``Q = −∂Π/∂P`` is zero), or
connected through passive branches (resistors, capacitors: :mod:`.circuits`) to ground or
to other conductors. In statics a resistor carries no current, so a resistor to ground
holds its conductor at 0 V (a short). The charge of a held conductor is its reaction.

A voltage source between two electrodes holds ``P_a = P_b + V(t)``. Sources join
conductors into groups that are trees (a loop of sources and grounds is refused); each
group has a root, its conductor held against ground if one is, else one that is no
source's ``a``, and every other conductor of the group follows the root:
``P_c = P_root + Σ ±V_j`` along the sources between them (``Wiring.against``, a tie with
an offset: ``constraints.Constraints``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from ..physics.section import Section
from ..scene.schema import Scene
from .constraints import Offsets, Tie
from .dofs import DofMap, field_components
from .mesh import PlateMesh

#: the name of the ground in a circuit's ``between``
GROUND = "ground"


@dataclass(frozen=True)
class Conductor:
    """Touching electrodes: one potential, the global unknown ``name`` (its first
    electrode's name), held by circuit element ``circuit`` (None: floating)."""

    name: str
    electrodes: tuple[str, ...]
    circuit: int | None = None

    @property
    def unknown(self) -> str:
        return f"P:{self.name}"


@dataclass(frozen=True)
class Branch:
    """A passive circuit element ``circuit.index``: a resistor (``value`` Ω) or a capacitor
    (``value`` F) from conductor ``a`` to conductor ``b`` (indices; ``b`` None: ground)."""

    index: int
    kind: str
    value: float
    a: int
    b: int | None
    initial_voltage: float | None = None


@dataclass(frozen=True)
class Source:
    """A voltage source ``circuit.index`` between conductors ``a`` and ``b`` (indices):
    ``P_a = P_b + V(t)``."""

    index: int
    a: int
    b: int


@dataclass(frozen=True)
class Wiring:
    """A scene's conductors and what they add to the Problem: global unknowns, ties,
    prescribed values and the scale key of each source."""

    conductors: tuple[Conductor, ...]
    cover: dict[int, np.ndarray]  # face -> (n_nodes,) conductor index covering it, or -1
    ties: tuple[Tie, ...] = ()
    #: global name -> value (ground: 0)
    prescribed: dict[str, float] = field(default_factory=dict)
    #: global name -> its load-scale key ("circuit.j")
    sources: dict[str, str] = field(default_factory=dict)
    #: the resistors and capacitors
    branches: tuple[Branch, ...] = ()
    #: the voltage sources between two conductors
    between: tuple[Source, ...] = ()
    #: global name -> (the global it follows, its offsets ((scale key, ±1), ...)):
    #: a conductor that sources hold against its group's root
    against: dict[str, tuple[str, Offsets]] = field(default_factory=dict)

    def globals_(self, field: str) -> tuple[tuple[str, str], ...]:
        return tuple((c.unknown, field) for c in self.conductors)


def _faces(scene: Scene) -> int:
    """The number of faces of the plate's stack: layers + 1."""
    return (len(scene.layers) or 1) + 1


def conductors(scene: Scene, mesh: PlateMesh) -> Wiring:
    """The conductors of the scene's electrodes (touching electrodes joined) and which
    conductor covers each node of each face."""
    n_faces = _faces(scene)
    names = [e.name for e in scene.electrodes]
    parent = list(range(len(names)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    covered: dict[int, np.ndarray] = {f: np.full(mesh.n_nodes, -1) for f in range(n_faces)}
    for i, electrode in enumerate(scene.electrodes):
        elements = mesh.select_elements(electrode.region, f"electrode.{i}.region")
        if elements.size == 0:
            raise SceneError(f"electrode.{i}.region", f"electrode {electrode.name!r} covers no "
                             "element (an element is inside when its centre is)",
                             "a region containing at least one element's centre")
        nodes = np.unique(mesh.elements[elements])
        for face in electrode.faces:
            if face >= n_faces:
                raise SceneError(f"electrode.{i}.faces", f"face {face} does not exist: the "
                                 f"stack has faces 0 (bottom) to {n_faces - 1} (top)",
                                 f"face numbers 0 … {n_faces - 1}")
            others = covered[face][nodes]
            for j in np.unique(others[others >= 0]):  # touching electrodes: one conductor
                parent[root(int(j))] = root(i)
            covered[face][nodes] = i
    groups: dict[int, list[int]] = {}
    for i in range(len(names)):
        groups.setdefault(root(i), []).append(i)
    conductor_of = np.full(len(names) + 1, -1)  # electrode -> conductor; [-1]: none
    result = []
    for members in sorted(groups.values()):
        conductor_of[members] = len(result)
        result.append(Conductor(names[members[0]], tuple(names[i] for i in members)))
    cover = {f: conductor_of[c] for f, c in covered.items()}
    return _held(scene, Wiring(tuple(result), cover))


def _held(scene: Scene, wiring: Wiring) -> Wiring:
    """The circuit elements that hold conductors (ground, a voltage against ground), the
    voltage sources between two conductors and the passive branches (resistors,
    capacitors) between conductors or to ground. The grounds and sources may form no
    loop (the voltage around it would be prescribed twice)."""
    by_electrode = {name: k for k, c in enumerate(wiring.conductors) for name in c.electrodes}
    held: dict[int, int] = {}
    branches: list[Branch] = []
    between: list[Source] = []
    ground = len(wiring.conductors)  # the ground's node in the graph of sources
    edges: list[tuple[int, int, int]] = []  # (node, node, element) of grounds and sources
    for j, element in enumerate(scene.circuits):
        key = f"circuit.{j}"
        ends = [n for n in element.between if n != GROUND]
        for name in ends:
            if name not in by_electrode:
                raise SceneError(f"{key}.between", f"{name!r} is not an electrode",
                                 ", ".join(by_electrode) + ", or \"ground\"")
        if not ends:
            raise SceneError(f"{key}.between", "both ends are the ground",
                             "an electrode and \"ground\", or two electrodes")
        a = by_electrode[ends[0]]
        b = by_electrode[ends[1]] if len(ends) == 2 else None
        if a == b:
            raise SceneError(f"{key}.between", f"{ends[0]!r} and {ends[1]!r} are one "
                             "conductor (their electrodes touch): the element is shorted",
                             "electrodes of two conductors")
        if element.is_passive:
            assert element.value is not None
            branches.append(Branch(j, element.kind, element.value, a, b,
                                   element.initial_voltage))
            continue
        if b is not None and element.kind != "voltage":
            raise SceneError(f"{key}.between", "a ground between two electrodes would join "
                             "their conductors, which is not modelled",
                             "[electrode] or [electrode, \"ground\"]")
        if b is None and a in held:
            raise SceneError(f"{key}.between", f"conductor {wiring.conductors[a].name!r} "
                             f"(electrodes {', '.join(wiring.conductors[a].electrodes)}) is "
                             f"already held by circuit.{held[a]}", "one element per conductor")
        u, v = a, ground if b is None else b
        loop = _path(edges, u, v)
        if loop is not None:
            raise SceneError(f"{key}.between", f"{_kind(element.kind)} closes a loop of "
                             "voltage sources and grounds with "
                             + ", ".join(f"circuit.{i}" for i in loop)
                             + ": the voltage around it would be prescribed twice",
                             "sources and grounds that form no loop")
        edges.append((u, v, j))
        if b is None:
            held[a] = j
        else:
            between.append(Source(j, a, b))
    conductors_ = tuple(Conductor(c.name, c.electrodes, held.get(k))
                        for k, c in enumerate(wiring.conductors))
    return Wiring(conductors_, wiring.cover, branches=tuple(branches), between=tuple(between))


def _path(edges: list[tuple[int, int, int]], start: int, end: int) -> list[int] | None:
    """The elements along the path from node ``start`` to ``end`` over ``edges`` (a
    forest), or None when they are not connected."""
    came: dict[int, tuple[int, int]] = {start: (start, -1)}  # node -> (previous, element)
    todo = [start]
    while todo:
        node = todo.pop()
        for u, v, j in edges:
            for here, there in ((u, v), (v, u)):
                if here == node and there not in came:
                    came[there] = (node, j)
                    todo.append(there)
    if end not in came:
        return None
    path, node = [], end
    while node != start:
        node, j = came[node]
        path.append(j)
    return sorted(path)


def _kind(kind: str) -> str:
    return "a voltage source" if kind == "voltage" else f"a {kind}"


def wire(scene: Scene, mesh: PlateMesh, dofs: DofMap, section: Section,
         wiring: Wiring) -> Wiring:
    """The ties of the layers between covered faces, the conductors' prescribed values and
    sources, after checking that every conductor's potential is determined."""
    ties: list[Tie] = []
    links: list[set[int]] = [set() for _ in wiring.conductors]
    tied_nodes: dict[str, np.ndarray] = {}
    for layer in section.piezo:
        k = layer.index
        bottom, top = wiring.cover[k], wiring.cover[k + 1]
        both = (bottom >= 0) & (top >= 0)
        tied_nodes[layer.name] = np.flatnonzero(both)
        value, *slopes = field_components(layer.field)
        for pair in {(int(b), int(t)) for b, t in zip(bottom[both], top[both], strict=True)}:
            nodes = np.flatnonzero(both & (bottom == pair[0]) & (top == pair[1]))
            b, t = (wiring.conductors[i] for i in pair)
            terms = () if pair[0] == pair[1] else ((t.unknown, 1.0), (b.unknown, -1.0))
            zero = np.concatenate([dofs.dofs(nodes, c) for c in slopes])
            ties.append(Tie(dofs.dofs(nodes, value), terms, zero))
            if pair[0] != pair[1]:
                links[pair[0]].add(pair[1])
                links[pair[1]].add(pair[0])
    _check_conflicts(scene, mesh, section, tied_nodes)
    grounded = {br.a for br in wiring.branches if br.b is None}
    for u, v in [(br.a, br.b) for br in wiring.branches if br.b is not None] + \
            [(s.a, s.b) for s in wiring.between]:
        links[u].add(v)
        links[v].add(u)
    _check_determined(scene, wiring, links, ties, grounded)
    prescribed: dict[str, float] = {}
    sources: dict[str, str] = {}
    for c in wiring.conductors:
        if c.circuit is None:
            continue
        element = scene.circuits[c.circuit]
        if element.kind == "ground":
            prescribed[c.unknown] = 0.0
        else:
            sources[c.unknown] = f"circuit.{c.circuit}"
    shorts: dict[int, int] = {}  # conductor -> the resistor to ground that shorts it
    if scene.analysis == "static":  # no current at equilibrium: a resistor is a short
        for br in wiring.branches:
            if br.kind != "resistor":
                continue
            if br.b is not None:
                raise SceneError(f"circuit.{br.index}.between", "in a static run a resistor "
                                 "is a short; between two electrodes it would join their "
                                 "conductors, which is not modelled",
                                 "a resistor to ground, or analysis = \"dynamic\" or "
                                 "\"harmonic\"")
            shorts.setdefault(br.a, br.index)
    against = _against(wiring, shorts, prescribed)
    return Wiring(wiring.conductors, wiring.cover, tuple(ties), prescribed, sources,
                  wiring.branches, wiring.between, against)


def _against(wiring: Wiring, shorts: dict[int, int],
             prescribed: dict[str, float]) -> dict[str, tuple[str, Offsets]]:
    """Each group of conductors the sources between electrodes join (a tree): its root
    and, for every other conductor, its offset from the root, ``P_c = P_root + Σ ±V_j``.
    The root is the group's conductor held against ground if there is one; else one a
    static run's resistor shorts (held at 0 V: added to ``prescribed``); else the first
    that is no source's ``a`` (so a lone source's ``a`` follows its ``b``)."""
    conductors = wiring.conductors
    neighbours: list[list[tuple[int, int, float]]] = [[] for _ in conductors]
    for s in wiring.between:  # (the other end, the source, P_other − P_here in V_j)
        neighbours[s.b].append((s.a, s.index, 1.0))
        neighbours[s.a].append((s.b, s.index, -1.0))
    is_a = {s.a for s in wiring.between}
    against: dict[str, tuple[str, Offsets]] = {}
    done: set[int] = set()
    for start in range(len(conductors)):
        if start in done:
            continue
        group, todo = {start}, [start]
        while todo:
            for other, _, _ in neighbours[todo.pop()]:
                if other not in group:
                    group.add(other)
                    todo.append(other)
        done |= group
        held = [k for k in sorted(group) if conductors[k].circuit is not None]
        shorted = [k for k in sorted(group) if k in shorts]
        if held:  # a source to ground drives the resistors' current: no short
            root = held[0]
        elif shorted:
            if len(shorted) > 1:
                names = ", ".join(conductors[k].name for k in shorted)
                last = max(shorts[k] for k in shorted)
                raise SceneError(f"circuit.{last}.between", "in a static run a "
                                 f"resistor is a short; resistors to ground from {names}, "
                                 "which voltage sources join, would share the sources' "
                                 "current (a divider), which is not modelled",
                                 "one resistor to ground per group of conductors that "
                                 "sources join, or analysis = \"dynamic\" or \"harmonic\"")
            root = shorted[0]
            prescribed[conductors[root].unknown] = 0.0
        else:
            root = min(k for k in group if k not in is_a)
        offsets: dict[int, dict[str, float]] = {root: {}}
        todo = [root]
        while todo:
            k = todo.pop()
            for other, j, sign in neighbours[k]:
                if other not in offsets:
                    key = f"circuit.{j}"
                    offsets[other] = {**offsets[k], key: offsets[k].get(key, 0.0) + sign}
                    todo.append(other)
        for k in sorted(group - {root}):
            against[conductors[k].unknown] = (conductors[root].unknown,
                                              tuple(offsets[k].items()))
    return against


def _check_conflicts(scene: Scene, mesh: PlateMesh, section: Section,
                     tied_nodes: dict[str, np.ndarray]) -> None:
    """A layer's potential on an electroded node is the conductors': a voltage load or a
    grounding [[bc]] on the same layer and node would prescribe it twice."""
    only = section.piezo[0].name if len(section.piezo) == 1 else None
    for i, load in enumerate(scene.loads):
        if load.kind != "voltage":
            continue
        layer = load.layer if load.layer is not None else only
        nodes = np.unique(mesh.elements[mesh.select_elements(load.region, f"load.{i}.region")])
        if layer is not None and np.intersect1d(nodes, tied_nodes.get(layer, [])).size:
            raise SceneError(f"load.{i}.region", "the voltage load prescribes the potential "
                             "difference where electrodes cover both faces of the layer",
                             "electrodes with a [[circuit]] voltage source, or a voltage "
                             "load where the layer has no electrodes")
    for i, bc in enumerate(scene.bcs):
        nodes = mesh.select_nodes(bc.at, f"bc.{i}.at")
        for layer in section.piezo:
            if bc.holds_potential(layer.name) and \
                    np.intersect1d(nodes, tied_nodes.get(layer.name, [])).size:
                raise SceneError(f"bc.{i}.fix", "the support holds a potential difference "
                                 "that electrodes set (both faces of the layer covered there)",
                                 "ground the electrode with a [[circuit]] kind = \"ground\"")


def _check_determined(scene: Scene, wiring: Wiring, links: list[set[int]],
                      ties: list[Tie], grounded: set[int]) -> None:
    """Each conductor's potential must enter a layer or a branch, and each group of
    conductors joined through layers and branches must have one held or connected to
    ground (``grounded``: by a branch): else a potential (or their common level, which no
    layer feels) has no equation."""
    key = {c.name: f"electrode.{[e.name for e in scene.electrodes].index(c.name)}"
           for c in wiring.conductors}
    for k, c in enumerate(wiring.conductors):
        if not links[k] and c.circuit is None and k not in grounded:
            raise SceneError(key[c.name], f"electrode {c.name!r} floats and no piezoelectric "
                             "layer lies between it and another electrode: its potential "
                             "enters no equation", "an electrode on the layer's other face, "
                             "or a [[circuit]] that holds it")
    seen: set[int] = set()
    for start in range(len(wiring.conductors)):
        if start in seen:
            continue
        group, todo = {start}, [start]
        while todo:
            for j in links[todo.pop()] - group:
                group.add(j)
                todo.append(j)
        seen |= group
        if all(wiring.conductors[j].circuit is None and j not in grounded for j in group):
            names = ", ".join(wiring.conductors[j].name for j in sorted(group))
            sourced = " and a voltage source between electrodes sets a difference" \
                if any(s.a in group for s in wiring.between) else ""
            raise SceneError("circuit", f"the conductors {names} all float: their common "
                             "potential has no equation (a layer feels only differences"
                             f"{sourced})",
                             f"a [[circuit]] kind = \"ground\" between [\"{wiring.conductors[start].name}\"]")


def terminals(scene: Scene, wiring: Wiring, x: np.ndarray, dofs: DofMap,
              forces: dict[str, float]) -> dict[str, dict[str, float]]:
    """Per conductor (by its first electrode's name): its potential V and its charge
    Q = −∂Π/∂P (the reaction of a held conductor; about 0 for a floating one)."""
    return {c.name: {"V": float(x[dofs.global_dof(c.unknown)]),
                     "Q": -float(forces[c.unknown])} for c in wiring.conductors}
