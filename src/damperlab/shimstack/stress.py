# SPDX-License-Identifier: Apache-2.0
"""Deflected shapes and bending stresses of the shims, and the design summary of a stack.

The stresses come from the curvature of the Hermite solution of :mod:`.plate`
at the state :func:`~.contact.solve_state` finds for one pressure drop.
"""

from __future__ import annotations

import warnings

import numpy as np

from .contact import lift_table, solve_state
from .plate import DEFAULT_ELEMENTS, PlateModel, hermite, plate_model
from .stack import Stack, select_stack

__all__ = ["deflected_shapes", "bending_stresses", "max_stress", "evaluate"]


# ---------------------------------------------------------------------------
# Shapes and stresses
# ---------------------------------------------------------------------------


def _shim_dofs(M: PlateModel, i, w):
    """Nodal (w, w') of shim ``i`` including the clamped node, shape (n+1, 2)."""
    n = int(M.n_nodes[i])
    o = int(M.offset[i])
    v = np.zeros((n + 1, 2))
    v[1:] = w[o : o + 2 * n].reshape(n, 2)
    return v


def deflected_shapes(stack: Stack, dp_Pa: float, n_r: int = 8, n_elements: int = DEFAULT_ELEMENTS):
    """Deflected shape of every shim at one ``dp``.

    Parameters
    ----------
    stack : Stack
    dp_Pa : float
    n_r : int
        Points per element (Hermite interpolation
        ``w(r) = N(r) . [w1, w1', w2, w2']``).

    Returns
    -------
    list of (r_m, w_m)
        One pair of arrays per shim, from the clamp to its OD; ``w`` is the
        mid-surface deflection away from the seat.
    """
    M = plate_model(stack, n_elements)
    w, _ = solve_state(M, float(dp_Pa))
    x = np.linspace(0.0, 1.0, n_r + 1)[:-1]
    out = []
    for i in range(len(stack.shims)):
        n = int(M.n_nodes[i])
        v = _shim_dofs(M, i, w)
        h = np.diff(M.nodes[: n + 1])
        N, _, _ = hermite(x[None, :], h[:, None])
        ue = np.concatenate([v[:-1], v[1:]], axis=1)  # (n, 4)
        we = np.einsum("eqi,ei->eq", N, ue).ravel()
        re = (M.nodes[:n, None] + h[:, None] * x[None, :]).ravel()
        out.append((np.append(re, M.nodes[n]), np.append(we, v[-1, 0])))
    return out


def bending_stresses(stack: Stack, dp_Pa: float, n_elements: int = DEFAULT_ELEMENTS):
    """Surface bending stresses of every shim at one ``dp``.

    ``sigma_r = E t/(2(1-nu^2)) (w'' + nu w'/r)``,
    ``sigma_t = E t/(2(1-nu^2)) (nu w'' + w'/r)`` (magnitudes at the
    surfaces ``z = +-t/2``; ``sigma = 6 M / t^2``), evaluated at both ends
    and three interior points of every element.

    Returns
    -------
    list of (r_m, sigma_r_Pa, sigma_t_Pa)
    """
    M = plate_model(stack, n_elements)
    w, _ = solve_state(M, float(dp_Pa))
    nu = stack.poisson_ratio
    x = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    out = []
    for i, s in enumerate(stack.shims):
        n = int(M.n_nodes[i])
        v = _shim_dofs(M, i, w)
        h = np.diff(M.nodes[: n + 1])
        _, dN, d2N = hermite(x[None, :], h[:, None])
        ue = np.concatenate([v[:-1], v[1:]], axis=1)
        w1 = np.einsum("eqi,ei->eq", dN, ue)
        w2 = np.einsum("eqi,ei->eq", d2N, ue)
        r = M.nodes[:n, None] + h[:, None] * x[None, :]
        c = stack.young_modulus_Pa * s.thickness_m / (2 * (1 - nu**2))
        out.append((r.ravel(), (c * (w2 + nu * w1 / r)).ravel(), (c * (nu * w2 + w1 / r)).ravel()))
    return out


def max_stress(stack: Stack, dp_Pa: float, n_elements: int = DEFAULT_ELEMENTS, return_warnings=False):
    """Peak bending stress in each shim at one ``dp``.

    The peak is the von Mises stress of the biaxial surface state,
    ``sigma_v = sqrt(sigma_r^2 - sigma_r sigma_t + sigma_t^2)``, maximised
    over the radius (see :func:`bending_stresses`).  Where it exceeds the
    stack's ``yield_stress`` a :class:`UserWarning` is issued: the shim
    would take a set.

    Returns
    -------
    ndarray
        Peak stress per shim, Pa.  With ``return_warnings=True`` a tuple
        ``(stresses, list_of_warning_strings)``.
    """
    peaks = []
    for _r, sr, st in bending_stresses(stack, dp_Pa, n_elements):
        peaks.append(float(np.max(np.sqrt(sr**2 - sr * st + st**2))))
    peaks = np.array(peaks)
    msgs = []
    if stack.yield_stress_Pa is not None:
        for i in np.flatnonzero(peaks > stack.yield_stress_Pa):
            msg = (
                f"{stack.file}: {stack.shims[i].source} (shim {i}) at dp = {dp_Pa / 1e5:g} bar: "
                f"peak bending stress {peaks[i] / 1e6:.0f} MPa exceeds yield_stress_MPa = "
                f"{stack.yield_stress_Pa / 1e6:g}: the stack would take a set"
            )
            warnings.warn(msg, UserWarning, stacklevel=2)
            msgs.append(msg)
    return (peaks, msgs) if return_warnings else peaks


def evaluate(path, valve=None, dp_bar=(0.5, 1, 2, 5, 10), overrides=None) -> dict:
    """Lift, flow area and stresses of a stack at given pressure drops.

    Parameters
    ----------
    path : str or Path
        A standalone stack file (``[stack]``) or a damper definition with
        ``[valves.<name>.stack]`` tables.
    valve : str, optional
        Which valve of a damper definition; needed when several have a stack.
    dp_bar : sequence of float
        Pressure drops, bar.
    overrides : list of str or dict, optional
        ``KEY=VALUE`` overrides of the file's tables by dotted key (see
        :func:`~damperlab.shimstack.stack.select_stack`).

    Returns
    -------
    dict
        ``dp_bar``, ``lift_mm``, ``flow_area_mm2`` (``A_bleed + pi D_seat y``,
        ``y`` clipped at the stop), ``breakpoints_bar``, ``max_stress_MPa``
        (peak over the stack, per dp), ``max_stress_per_shim_MPa`` (per dp,
        per shim), ``warnings`` (list of str).
    """
    stack = select_stack(path, valve, overrides)
    dp = np.asarray([float(x) for x in dp_bar]) * 1e5
    dp_max = max(200e5, float(dp.max(initial=0.0)))
    table = lift_table(stack, dp_max)
    lift = table.lift(dp)
    area = stack.flow_area_m2(lift)
    warns, per_shim = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for p in dp:
            sig, msgs = max_stress(stack, max(float(p), 0.0), return_warnings=True)
            per_shim.append([float(x) / 1e6 for x in sig])
            warns.extend(msgs)
    return {
        "dp_bar": [float(x) for x in dp / 1e5],
        "lift_mm": [float(x) * 1e3 for x in lift],
        "flow_area_mm2": [float(x) * 1e6 for x in area],
        "breakpoints_bar": [float(x) / 1e5 for x in table.breakpoints_Pa],
        "max_stress_MPa": [max(s) for s in per_shim],
        "max_stress_per_shim_MPa": per_shim,
        "warnings": list(stack.warnings) + warns,
    }
