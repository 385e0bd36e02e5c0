# SPDX-License-Identifier: Apache-2.0
"""The parts of a network template: its valves, its quasi-static flow graph, the
geometry it derives, the network it builds, and the template record itself.

A template is data plus three functions (``geometry``, ``check``, ``build``).
Nothing outside :mod:`damperlab.templates` knows a template by name: the
definition reader, :class:`damperlab.model.Damper`, the result, the CSV writers,
the CLI and the FMU export ask the template for its tables, nodes, valves and
flow graph.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .._core import Params

#: Schema default of a key that a definition must give.  It lives here, not in
#: :mod:`damperlab.definition`, so that template modules need not import the
#: definition module that imports them.
REQUIRED = object()


@dataclass(frozen=True)
class Valve:
    """A valve of a template: a ``[valves.<name>]`` table in the definition.

    Parameters
    ----------
    name : str
        Table name (``piston_rebound``); also the element's name in results,
        CSV columns (``lift_<name>_mm``) and FMU variables (``lift_<name>``).
    number : int
        The valve's number ``i`` of the thesis aliases ``K<i>`` and
        ``ScaleAch<i>``.  Numbers run 1..n in declaration order, which is the
        order of the elements in the core and of the FMU's ``K<i>`` parameters.
    frm, to : str
        Node names; positive flow runs ``frm -> to``.
    description : str
        One line for documentation and messages.
    kind : str
        The valve's parameter table (a key of :data:`Template.valve_kinds` or
        ``"shim_stack"``): which keys its ``[valves.<name>]`` table takes.  A
        ``shim_stack`` valve has a ``[stack]`` that :meth:`Damper.valves` solves
        into a lift table; any other kind is compiled by the template's ``build``.
    """

    name: str
    number: int
    frm: str
    to: str
    description: str
    kind: str = "shim_stack"


@dataclass(frozen=True)
class FlowStep:
    """One unknown pressure of the incompressible, quasi-static solve.

    In the quasi-static limit the oil is incompressible, so the net volume flow
    from ``known`` into ``node`` equals the rate of change of the volume of
    ``node`` and of every node that is filled only through it:
    ``Q(p_known, p_node) = area(g) * v``, with ``area`` that volume's
    ``dV/dx`` (m2).  ``Q`` falls as ``p_node`` rises, so a bracketing root
    finder gives ``p_node``.  The steps form a tree rooted at the gas node
    (whose pressure is the gas law's); :meth:`Damper.quasi_static_force` solves
    them in order.

    Parameters
    ----------
    node : str
        The node whose pressure this step finds.
    known : str
        A node whose pressure is already known (the gas node or an earlier step's).
    area : callable
        ``area(geometry) -> float``: ``dV/dx`` (m2) of ``node`` and the nodes behind it.
    via : tuple of str
        Nodes without a volume change in series between ``node`` and ``known``
        (the TTX's cavity between a shim valve and its poppet).  For each trial
        pressure of ``node`` the pressure of a ``via`` node is the one at which
        its net inflow from ``node`` and ``known`` is zero (it falls as that
        pressure rises), and the flow from it into ``node`` counts toward
        ``node``'s balance.
    """

    node: str
    known: str
    area: Callable
    via: tuple = ()


@dataclass
class Geometry:
    """Areas (m2) and volumes (m3) of a network template, derived from the definition.

    ``A_piston = pi D^2/4``, ``A_rod = pi d^2/4``, ``A_annulus = A_piston - A_rod``;
    chamber volumes at mid-stroke are area times length plus dead volume. In the
    mono-tube the compression chamber holds oil and the gas behind the floating
    piston (``V_compression0`` is both), and there is no reservoir
    (``V_reservoir = 0``).  Code outside the template reads only ``A_piston``,
    ``A_rod``, ``A_annulus``, ``V_gas0``, ``x_min``, ``x_max`` and ``bore``; a
    template may return a subclass with more fields.
    """

    A_piston: float
    A_rod: float
    A_annulus: float
    V_rebound0: float
    V_compression0: float
    V_reservoir: float
    V_gas0: float
    x_min: float
    x_max: float
    c_wall: float
    bore: float


class Network:
    """What a template's ``build`` adds to the core's parameter block, by name.

    ``build(P, net)`` calls the core's ``P.add_node``/``P.add_valve``/``P.add_gap``
    (or any other adder) through this record, which keeps the node indices and
    the element names and node pairs that results, the FMU and the quasi-static
    solve use.

    Parameters
    ----------
    P : damperlab._core.Params
        The block being filled.
    definition : damperlab.definition.Definition
    geometry : Geometry
    p_gas0 : float
        Absolute gas pressure at mid-stroke at the fill temperature (Pa).
    valves : dict
        ``name -> damperlab.model.ValveTable`` of the template's shim-stack valves.

    Attributes
    ----------
    nodes : dict
        Node name -> core index, in the order added.
    dVdx : dict
        Node name -> ``dV/dx`` (m2) as given to the core.
    element_names : list of str
    element_nodes : list of (int, int)
        ``(from, to)`` node indices of each element, in core order.
    element_kinds : list of str
        ``"valve"``, ``"gap"`` or what ``build`` gave :meth:`element`; every element
        but a gap has a lift (``Result.lift``, the FMU's ``lift_<name>``).
    """

    def __init__(self, P: Params, definition: Any, geometry: Geometry, p_gas0: float, valves: dict[str, Any]) -> None:
        self.P = P
        self.definition = definition
        self.g = geometry
        self.p_gas0 = p_gas0
        self.valves = valves
        self.nodes: dict = {}
        self.dVdx: dict = {}
        self.element_names: list = []
        self.element_nodes: list = []
        self.element_kinds: list = []

    def node(
        self, name: str, V0: float, dVdx: float, c_wall: float = 0.0, gas: bool = False, gas_V0: float = 0.0
    ) -> int:
        """Add a chamber of volume ``V0 + dVdx x`` (m3); a gas node holds ``gas_V0`` (m3)
        of gas at ``p_gas0`` at mid-stroke."""
        if gas:
            i = self.P.add_node(V0, dVdx, c_wall, True, gas_V0, self.p_gas0)
        else:
            i = self.P.add_node(V0, dVdx, c_wall)
        self.nodes[name] = i
        self.dVdx[name] = dVdx
        return i

    def element(self, name: str, frm: str, to: str, index: int, kind: str = "valve") -> int:
        """Record an element that ``build`` added itself (``index`` is what the core's adder returned;
        ``kind`` ``"gap"`` for an element without a lift)."""
        if index != len(self.element_names):
            raise RuntimeError(f"element {name!r}: core index {index}, expected {len(self.element_names)}")
        self.element_names.append(name)
        self.element_nodes.append((self.nodes[frm], self.nodes[to]))
        self.element_kinds.append(kind)
        return index

    def valve(self, name: str) -> int:
        """Add the shim-stack valve ``name`` between its nodes (``P.add_valve``)."""
        vt = self.valves[name]
        a, b = self.nodes[vt.frm], self.nodes[vt.to]
        k = self.P.add_valve(
            a,
            b,
            vt.Cd,
            vt.bleed_area_m2,
            vt.seat_diameter_m,
            vt.channel_area_m2,
            vt.area_gain,
            vt.channel_scale,
            vt.max_lift_m,
            vt.d_h,
            vt.dp_Pa,
            vt.lift_m,
        )
        return self.element(name, vt.frm, vt.to, k)

    def gap(self, name: str, frm: str, to: str, D: float, b: float, l: float, wall_sign: float) -> int:
        """Add an annular gap of diameter ``D``, clearance ``b`` and length ``l`` (m) (``P.add_gap``)."""
        k = self.P.add_gap(self.nodes[frm], self.nodes[to], D, b, l, wall_sign)
        return self.element(name, frm, to, k, kind="gap")


@dataclass(frozen=True)
class Template:
    """A hydraulic network template: everything the package needs to know of a topology.

    Parameters
    ----------
    name : str
        The ``[damper] template`` value that selects it.
    description : str
        One line for documentation and messages.
    schema : dict
        ``table -> {key: (unit, default, low, high, description)}``: the keys this
        template adds to the shared tables of :data:`damperlab.definition.SCHEMA`
        (its ``geometry`` and ``gas`` keys), in the same form; ``default`` is
        :data:`REQUIRED` for a key that must be given.
    nodes : tuple of str
        Node (chamber) names in core order. Results (``Result.pressure``,
        ``Result.p_<node>``), CSV columns (``p_<node>_bar``) and FMU variables
        (``p_<node>``, ``m_<node>_dev``) are named after them.
    gas_node : str
        The node that holds the gas; its pressure is ``Result.p_gas``.
    valves : tuple of Valve
        The ``[valves.<name>]`` tables, numbered 1..n in order.
    geometry : callable
        ``geometry(definition) -> Geometry`` (SI units).
    check : callable
        ``check(definition)``: consistency checks of the geometry beyond the
        per-key ranges; raises ``definition.error(key, value, reason)``.
    build : callable
        ``build(P, net)``: add the nodes (in ``nodes`` order) and the elements
        through the :class:`Network` ``net``.
    quasi_static : tuple of FlowStep
        The flow graph of :meth:`damperlab.model.Damper.quasi_static_force`: one
        step per node other than the gas node, each from a node already known.
    valve_kinds : dict
        ``kind -> {key: (unit, default, low, high, description)}``: parameter
        tables of valve kinds other than ``shim_stack``, for the valves that use
        them (compiled by ``build``).
    aliases : dict
        Extra short names of dotted keys (``{"s_rel": "gas.oil_level_rel"}``); ``K<i>``
        and ``ScaleAch<i>`` of every valve whose kind has ``area_gain`` /
        ``channel_scale`` are added automatically.
    """

    name: str
    description: str
    schema: dict
    nodes: tuple
    gas_node: str
    valves: tuple
    geometry: Callable
    check: Callable
    build: Callable
    quasi_static: tuple
    valve_kinds: dict = field(default_factory=dict)
    aliases: dict = field(default_factory=dict)

    @property
    def gas_index(self) -> int:
        """Core index of the gas node."""
        return self.nodes.index(self.gas_node)

    @property
    def valve_set(self) -> dict:
        """``name -> (number, from, to, description)`` of the valves."""
        return {v.name: (v.number, v.frm, v.to, v.description) for v in self.valves}
