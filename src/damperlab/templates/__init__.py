# SPDX-License-Identifier: Apache-2.0
"""Network templates: one module per topology, found by name in a registry.

A template (:class:`Template`) declares its definition keys, its nodes and gas
node, its valves, its geometry and checks, how it builds the core's network,
and the quasi-static flow graph.  ``[damper] template = "<name>"`` selects it.

Examples
--------
>>> from damperlab import templates
>>> templates.names()
['mono_tube', 'ttx', 'twin_tube']
>>> templates.get("twin_tube").nodes
('rebound', 'compression', 'reservoir')
>>> templates.get("mono_tube").gas_node
'compression'
"""

from __future__ import annotations

from .base import FlowStep, Geometry, Network, Template, Valve

_REGISTRY: dict = {}


def register(template: Template, replace: bool = False) -> Template:
    """Add a template to the registry (a test may register its own).

    Parameters
    ----------
    template : Template
    replace : bool
        Allow replacing a template of the same name.

    Returns
    -------
    Template
        The template, checked: the gas node is one of its nodes, the valves are
        numbered 1..n in order and join known nodes, and the quasi-static steps
        reach every node but the gas node, each from a node already known.

    Raises
    ------
    ValueError
        If the template is inconsistent, or the name is taken and ``replace`` is false.
    """
    _check(template)
    if template.name in _REGISTRY and not replace:
        raise ValueError(f"a network template named {template.name!r} is already registered")
    _REGISTRY[template.name] = template
    return template


def unregister(name: str) -> None:
    """Remove a template from the registry (for tests that registered their own)."""
    _REGISTRY.pop(name, None)


def get(name: str) -> Template:
    """The template of that name.

    Raises
    ------
    KeyError
        If no template of that name is registered.
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"no network template {name!r}; registered: {names()}") from None


def names() -> list:
    """Names of the registered templates, sorted."""
    return sorted(_REGISTRY)


def _check(t: Template) -> None:
    nodes = tuple(t.nodes)
    if len(set(nodes)) != len(nodes) or not nodes:
        raise ValueError(f"template {t.name!r}: node names must be unique and non-empty: {nodes}")
    if t.gas_node not in nodes:
        raise ValueError(f"template {t.name!r}: the gas node {t.gas_node!r} is not one of its nodes {nodes}")
    for i, v in enumerate(t.valves, 1):
        if v.number != i:
            raise ValueError(
                f"template {t.name!r}: valve {v.name!r} has number {v.number}; valves are numbered "
                f"1..n in order (K1, K2, ...)"
            )
        if v.frm not in nodes or v.to not in nodes:
            raise ValueError(f"template {t.name!r}: valve {v.name!r} joins unknown nodes {v.frm!r} -> {v.to!r}")
        if v.kind != "shim_stack" and v.kind not in t.valve_kinds:
            raise ValueError(
                f"template {t.name!r}: valve {v.name!r} has kind {v.kind!r} without a table in valve_kinds"
            )
    known = {t.gas_node}
    for s in t.quasi_static:
        if s.known not in known:
            raise ValueError(
                f"template {t.name!r}: quasi-static step for {s.node!r} starts from {s.known!r}, "
                "whose pressure is not known yet"
            )
        for n in (s.node,) + tuple(s.via):
            if n in known or n not in nodes:
                raise ValueError(
                    f"template {t.name!r}: quasi-static step for {s.node!r}: {n!r} is not an unsolved node"
                )
            known.add(n)
    if known != set(nodes):
        raise ValueError(f"template {t.name!r}: the quasi-static steps leave {sorted(set(nodes) - known)} unsolved")


def _register_builtins() -> None:
    from . import mono_tube, ttx, twin_tube

    for m in (twin_tube, mono_tube, ttx):
        register(m.TEMPLATE)


_register_builtins()

__all__ = ["Template", "Valve", "FlowStep", "Geometry", "Network", "register", "unregister", "get", "names"]
