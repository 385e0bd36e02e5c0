# SPDX-License-Identifier: Apache-2.0
"""The plate model: annular Kirchhoff plates in closed form and by cubic Hermite elements.

Every shim is an axisymmetric Kirchhoff annular plate, clamped at the clamp
radius ``b`` (``w = w' = 0``) and free at its own outer radius ``a_i``
(``M_r = V = 0``), with flexural rigidity ``D = E t^3 / (12 (1 - nu^2))``.
The plates are discretised with cubic Hermite elements in ``r`` on one radial
grid shared by all shims, so that neighbouring shims have coincident nodes;
:func:`plate_model` assembles the stiffness, the loads and the contact
geometry of a stack into a :class:`PlateModel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .stack import Stack

__all__ = ["DEFAULT_ELEMENTS", "flexural_rigidity", "closed_form_annular_plate", "hermite", "PlateModel", "plate_model"]

DEFAULT_ELEMENTS = 24
"""Default number of elements between the clamp and the largest shim OD."""


# ---------------------------------------------------------------------------
# Plate formulas
# ---------------------------------------------------------------------------


def flexural_rigidity(E, t, nu):
    """Plate flexural rigidity ``D = E t^3 / (12 (1 - nu^2))`` (thesis eq. 10 has ``1 - nu``: wrong)."""
    return E * t**3 / (12.0 * (1.0 - nu**2))


def closed_form_annular_plate(a, b, t, E, nu, q=0.0, P=0.0, r=None):
    """Exact Kirchhoff solution, annular plate clamped at ``b``, free at ``a``.

    ``w = A + B rho^2 + C ln rho + E' rho^2 ln rho + q a^4 rho^4 / (64 D)``
    with ``rho = r/a`` and the constants from ``w(b) = w'(b) = 0``,
    ``M_r(a) = 0`` and ``D d/dr(nabla^2 w)(a) = -P / (2 pi a)`` (free edge
    with the total ring load ``P`` on it; ``P = 0`` gives ``V = 0``).
    Loads: uniform pressure ``q`` on the whole annulus (Timoshenko Table 3
    case 7) and total line load ``P`` along the outer edge (case 8).

    Parameters
    ----------
    a, b, t, E, nu : float
        Outer and inner radius, thickness, Young's modulus, Poisson ratio.
    q, P : float
        Pressure (Pa) and total edge load (N), positive in ``+w``.
    r : array_like, optional
        Radii for the deflection; default ``a``.

    Returns
    -------
    w : ndarray or float
        Deflection at ``r``.
    sigma_b : float
        Radial bending stress magnitude at the clamp,
        ``6 |M_r(b)| / t^2 = 6 D |w''(b)| / t^2``.
    """
    D = flexural_rigidity(E, t, nu)
    beta = b / a
    Q = q * a**4 / (64.0 * D)
    lb = math.log(beta)
    M = np.array(
        [
            [1.0, beta**2, lb, beta**2 * lb],
            [0.0, 2 * beta, 1 / beta, 2 * beta * lb + beta],
            [0.0, 2 + 2 * nu, -1 + nu, 3 + nu],
            [0.0, 0.0, 0.0, 4.0],
        ]
    )
    rhs = np.array(
        [
            -Q * beta**4,
            -4 * Q * beta**3,
            -(12 * Q + 4 * nu * Q),
            -32 * Q - P * a**2 / (2 * math.pi * D),
        ]
    )
    A, B, C, Ee = np.linalg.solve(M, rhs)
    rr = np.asarray(a if r is None else r, dtype=float) / a
    with np.errstate(divide="ignore"):
        lr = np.log(rr)
    w = A + B * rr**2 + C * lr + Ee * rr**2 * lr + Q * rr**4
    wrr_b = 2 * B - C / beta**2 + Ee * (2 * lb + 3) + 12 * Q * beta**2
    sigma_b = 6.0 * D * abs(wrr_b) / (a**2 * t**2)
    return (float(w) if np.ndim(w) == 0 else w), sigma_b


# ---------------------------------------------------------------------------
# Finite-element model
# ---------------------------------------------------------------------------

_GX, _GW = np.polynomial.legendre.leggauss(8)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW


def hermite(xi, h):
    """Cubic Hermite shape functions on an element of length ``h``.

    ``N = [1 - 3x^2 + 2x^3, h(x - 2x^2 + x^3), 3x^2 - 2x^3, h(-x^2 + x^3)]``
    with ``x = (r - r1)/h``; returns ``N, dN/dr, d2N/dr2`` with shape
    ``broadcast(xi, h) + (4,)``.
    """
    x = np.asarray(xi, float)
    h = np.asarray(h, float)
    x, h = np.broadcast_arrays(x, h)
    N = np.stack(
        [1 - 3 * x**2 + 2 * x**3, h * (x - 2 * x**2 + x**3), 3 * x**2 - 2 * x**3, h * (-(x**2) + x**3)], axis=-1
    )
    dN = (
        np.stack([-6 * x + 6 * x**2, h * (1 - 4 * x + 3 * x**2), 6 * x - 6 * x**2, h * (-2 * x + 3 * x**2)], axis=-1)
        / h[..., None]
    )
    d2N = np.stack([-6 + 12 * x, h * (-4 + 6 * x), 6 - 12 * x, h * (-2 + 6 * x)], axis=-1) / (h[..., None] ** 2)
    return N, dN, d2N


@dataclass
class PlateModel:
    """The assembled axisymmetric plate model of a stack: grid, reduced flexibility and contact pairs."""

    stack: Stack
    nodes: np.ndarray  # common radial grid, nodes[0] = clamp radius
    n_nodes: np.ndarray  # per shim: index of its outer node
    offset: np.ndarray  # per shim: first global DOF (shared by the shims of one pack)
    ndof: int
    Y: np.ndarray  # Kinv C^T, (ndof, m)
    u0: np.ndarray  # Kinv f0 (preload)
    u1: np.ndarray  # Kinv f1 (unit dp)
    g: np.ndarray  # initial gaps
    kind: np.ndarray  # 0 contact, 1 seat, 2 stop
    pair: np.ndarray  # (m, 2) shim indices of contacts (-1 for seat/stop)
    cnode: np.ndarray  # element index of a contact, node index of seat/stop
    G: np.ndarray  # C Kinv C^T
    q0: np.ndarray  # C u0 - g
    q1: np.ndarray  # C u1
    seat_dof: int
    hseat: np.ndarray  # (Kinv C^T)[seat_dof, :]


def _node_of(nodes, r):
    j = int(np.argmin(np.abs(nodes - r)))
    return j


def _grid(stack: Stack, n_elements: int) -> np.ndarray:
    b = stack.clamp_radius_m
    radii = (
        [b]
        + [s.radius_m for s in stack.shims]
        + [stack.seat_radius_m, stack.port_inner_radius_m, stack.port_outer_radius_m]
    )
    if stack.spring is not None:
        radii.append(stack.spring.radius_m)
    a_max = max(s.radius_m for s in stack.shims)
    radii = np.unique(np.round(np.asarray(radii) / a_max, 12)) * a_max
    h = (a_max - b) / n_elements
    pts = [radii[:1]]
    for r0, r1 in zip(radii[:-1], radii[1:]):
        m = max(1, int(math.ceil((r1 - r0) / h - 1e-9)))
        pts.append(np.linspace(r0, r1, m + 1)[1:])
    return np.concatenate(pts)


def _packs(shims):
    """Runs of identical adjacent shims: ``[(first index, count), ...]``.

    Identical shims (same OD, thickness, bleed) in contact bend together: with
    no friction between them a pack of ``n`` has the rigidity ``n D`` of one
    plate, ``D = E t^3 / (12 (1 - nu^2))``, and each carries ``1/n`` of the
    moment at the pack's common curvature.  Solving the pack as one plate makes
    the cost independent of ``count`` (checked against the shim-by-shim
    solution for n = 2..5 in tests/test_shimstack.py).
    """
    out = []
    for i, sh in enumerate(shims):
        if out and shims[out[-1][0]] == sh:
            out[-1][1] += 1
        else:
            out.append([i, 1])
    return [tuple(p) for p in out]


@lru_cache(maxsize=64)
def plate_model(stack: Stack, n_elements: int = DEFAULT_ELEMENTS) -> PlateModel:
    """Assemble the Kirchhoff plate finite elements of ``stack`` and condense them onto its contacts (cached)."""
    nu = stack.poisson_ratio
    E = stack.young_modulus_Pa
    nodes = _grid(stack, n_elements)
    ne = len(nodes) - 1
    h = np.diff(nodes)
    # element matrices for D = 1, all elements at once: (ne, 4, 4)
    _, dN, d2N = hermite(_GX[None, :], h[:, None])  # (ne, nq, 4)
    r = nodes[:-1, None] + h[:, None] * _GX[None, :]  # (ne, nq)
    wq = 2 * math.pi * _GW[None, :] * h[:, None] * r  # 2 pi r dr
    Bt = dN / r[..., None]  # w'/r
    Ke = (
        np.einsum("eq,eqi,eqj->eij", wq, d2N, d2N)
        + nu * (np.einsum("eq,eqi,eqj->eij", wq, d2N, Bt) + np.einsum("eq,eqi,eqj->eij", wq, Bt, d2N))
        + np.einsum("eq,eqi,eqj->eij", wq, Bt, Bt)
    )
    N, _, _ = hermite(_GX[None, :], h[:, None])
    fe = np.einsum("eq,eqi->ei", wq, N)  # unit pressure

    packs = _packs(stack.shims)
    shims = [stack.shims[i] for i, _ in packs]  # one plate per pack
    counts = [c for _, c in packs]
    pack_of = np.concatenate([np.full(c, k) for k, (_, c) in enumerate(packs)])
    first = [i for i, _ in packs]
    last = [i + c - 1 for i, c in packs]
    nsh = len(shims)
    n_nodes = np.array([_node_of(nodes, s.radius_m) for s in shims])
    ndofs = 2 * n_nodes
    offset = np.concatenate([[0], np.cumsum(ndofs)[:-1]])
    ndof = int(ndofs.sum())

    j_seat = _node_of(nodes, stack.seat_radius_m)
    j_pin = _node_of(nodes, stack.port_inner_radius_m)
    j_pout = _node_of(nodes, stack.port_outer_radius_m)

    def wdof(i, j):
        return int(offset[i] + 2 * (j - 1))

    Kblocks = []
    f0 = np.zeros(ndof)
    f1 = np.zeros(ndof)
    spring_shim = -1
    if stack.spring is not None:
        j_sp = _node_of(nodes, stack.spring.radius_m)
        spring_shim = max(i for i in range(nsh) if n_nodes[i] >= j_sp)
    eidx = np.arange(ne)
    L = np.stack([2 * eidx, 2 * eidx + 1, 2 * eidx + 2, 2 * eidx + 3], axis=1)  # +2 shifted
    for i, s in enumerate(shims):
        n = int(n_nodes[i])
        D = counts[i] * flexural_rigidity(E, s.thickness_m, nu)
        Kx = np.zeros((2 * n + 2, 2 * n + 2))
        Li = L[:n]
        np.add.at(Kx, (Li[:, :, None], Li[:, None, :]), D * Ke[:n])
        K = Kx[2:, 2:]
        if i == spring_shim:
            K[2 * (j_sp - 1), 2 * (j_sp - 1)] += stack.spring.rate_N_per_m
            f0[wdof(i, j_sp)] -= stack.spring.preload_N
        if i == 0:
            fx = np.zeros(2 * n + 2)
            np.add.at(fx, L[j_pin:j_pout], fe[j_pin:j_pout])
            f1[offset[0] : offset[0] + 2 * n] = fx[2:]
        Kblocks.append(np.linalg.inv(K))

    # constraints  C w <= g, reactions lam >= 0 enter as K w = f - C^T lam
    rows, kind, pair, cnode, g = [], [], [], [], []

    def ring(sign, dof):
        c = np.zeros(ndof)
        c[dof] = sign
        return c

    seat_dof = wdof(0, j_seat)
    rows.append(ring(-1.0, seat_dof))
    g.append(-stack.seat_preload_m)
    kind.append(1)
    pair.append((-1, -1))
    cnode.append(j_seat)
    if stack.max_lift_m is not None:
        rows.append(ring(1.0, seat_dof))
        g.append(stack.seat_preload_m + stack.max_lift_m)
        kind.append(2)
        pair.append((-1, -1))
        cnode.append(j_seat)
    # contact: uniform contact pressure per element between the two shims that
    # are neighbours on it; the row is the area-weighted mean gap
    # (f_e / A_e) . (u_p - u_q) <= g, with f_e = int N 2 pi r dr, A_e = int 2 pi r dr
    thick = np.array([c * s.thickness_m for s, c in zip(shims, counts)])
    area = math.pi * (nodes[1:] ** 2 - nodes[:-1] ** 2)
    for e in range(ne):
        present = [i for i in range(nsh) if n_nodes[i] >= e + 1]
        for p, qq in zip(present[:-1], present[1:]):
            c = np.zeros(ndof)
            for i, sgn in ((p, 1.0), (qq, -1.0)):
                loc = offset[i] + np.arange(2 * e - 2, 2 * e + 2)
                ok = loc >= offset[i]
                c[loc[ok]] += sgn * fe[e][ok] / area[e]
            rows.append(c)
            g.append(float(thick[p + 1 : qq].sum()))
            kind.append(0)
            pair.append((last[p], first[qq]))
            cnode.append(e)
    C = np.array(rows)
    g = np.array(g)
    Y = np.zeros((ndof, len(rows)))  # Kinv C^T, block by block
    for i in range(nsh):
        o, n2 = int(offset[i]), int(2 * n_nodes[i])
        Ci = C[:, o : o + n2]
        ri = np.flatnonzero(np.any(Ci != 0.0, axis=1))  # the rows that touch shim i
        Y[o : o + n2, ri] = Kblocks[i] @ Ci[ri].T
    from scipy import sparse  # imported where used (a cached lift table needs no scipy)

    G = sparse.csr_matrix(C) @ Y
    G = 0.5 * (G + G.T)
    u0 = np.concatenate([Kb @ f0[int(o) : int(o) + Kb.shape[0]] for Kb, o in zip(Kblocks, offset)])
    u1 = np.concatenate([Kb @ f1[int(o) : int(o) + Kb.shape[0]] for Kb, o in zip(Kblocks, offset)])
    q0 = C @ u0 - g
    q1 = C @ u1
    return PlateModel(
        stack,
        nodes,
        n_nodes[pack_of],
        offset[pack_of],
        ndof,
        Y,
        u0,
        u1,
        g,
        np.array(kind),
        np.array(pair),
        np.array(cnode),
        G,
        q0,
        q1,
        seat_dof,
        Y[seat_dof].copy(),
    )
