# SPDX-License-Identifier: Apache-2.0
r"""Four-post rig and vehicle ride models: the damper in a car.

Two ride models in vertical dynamics share one co-simulation master:

- a **quarter car**: sprung mass :math:`m_s`, unsprung mass :math:`m_u`, wheel-rate
  spring :math:`k`, tyre stiffness :math:`k_t` and damping :math:`c_t`, the damper at
  motion ratio :math:`i_d`, optionally a top-mount bushing in series;
- a **7-DOF four-post full vehicle**: body heave :math:`z`, pitch :math:`\theta`
  (positive nose down) and roll :math:`\varphi` (positive left side up), and four wheel
  hops :math:`w_i`, with per-axle motion ratios, springs, anti-roll bars and tyres.

Equations (corner :math:`i` at :math:`(x_i, y_i)` from the centre of gravity, :math:`x`
forward, :math:`y` left).  Body displacement at the corner
:math:`u_i = z - x_i\theta + y_i\varphi`, i.e. :math:`u = T q_b`; suspension extension at
the wheel :math:`s = T q_b - w`; damper extension :math:`x_{d,i} = x_{d0,i} + i_{d,i} s_i
- \delta_i` (:math:`\delta` the top-mount deflection) and force :math:`F_i` (positive in
tension).  With the wheel rates :math:`K_s = \mathrm{diag}(k_i i_{s,i}^2) + K_{arb}`
(:math:`K_{arb}` couples left and right of an axle: :math:`k_{arb}(s_L - s_R)`):

.. math::

    M_b \ddot q_b &= T^\top \left(-K_s s - i_d F\right) \\
    m_{u,i} \ddot w_i &= (K_s s)_i + i_{d,i} F_i - k_{t,i}(w_i - r_i) - c_{t,i}(\dot w_i - \dot r_i) \\
    c_{b,i} \dot\delta_i + k_{b,i} \delta_i &= F_i

in coordinates measured from the design position, where gravity and the spring
preloads cancel (the preloads carry the static axle loads :math:`m g\,b/L`,
:math:`m g\,a/L`).  The vehicle is linear apart from the dampers, so it is written
:math:`\dot X = A X + B u` with :math:`u = (r, \dot r, F)`.

**Discretisation.**  Over each communication step :math:`h` the linear part is solved
exactly for inputs that vary linearly in the step (first-order hold of the post
displacement, post velocity and damper force):
:math:`X_{n+1} = \Phi X_n + \Gamma_0 u_n + \Gamma_1 (u_{n+1} - u_n)`, with
:math:`\Phi, \Gamma_0, \Gamma_1` the blocks of ``scipy.linalg.expm`` of the augmented
matrix :math:`[[A h, B h, 0], [0, 0, I], [0, 0, 0]]`.

**Tyres and end stops (piecewise linear).**  The tyre is unilateral:
:math:`F_{tyre} = \max(0, F_{static} + k_t (r - w) + c_t (\dot r - \dot w))`.  An
end stop is a spring :math:`k (x_d - x_s)` beyond its touch point :math:`x_s`, in parallel
with the damper (:class:`~damperlab.vehicle.coupling.Stops`).  Both are linear once it is
known which tyres touch and which stops are engaged, so each such pattern is its own
linear vehicle, discretised exactly as above (once, when first met).  The pattern of a
step is the one at its start; when the end of the step has another one, the switch is
located by the secant of the switching function (tyre load, stop clearance) and the step
is split there, so the wheel leaves the post and lands within the step, not on the grid.

**Coupling (implicit).**  The end state is affine in the end force,
:math:`X_{n+1} = X_b + \Gamma_F F_{n+1}`, and so are the dampers' end extension and
velocity (:math:`v_{n+1} = V_0 + V_1 F_{n+1}`).  Each damper is advanced from
:math:`t_n` to :math:`t_{n+1}` with inputs that go linearly from their values at
:math:`t_n` to those ends (native core: ``dl_solver_cosim_step``; FMU:
``fmi2SetRealInputDerivatives``; table and linear: evaluated at the end velocity) and
returns :math:`D(F_{n+1})`; the rig solves :math:`D(F) = F` by Newton with a secant
estimate :math:`\hat c` of the damper's tangent damping,
:math:`F \leftarrow F + (D - F)/(1 - \hat c V_{1,ii})`, taking the step again from a
saved damper state (``save``/``restore``; ``fmi2GetFMUstate``/``SetFMUstate``) until
:math:`|\hat c V_{1,ii} \Delta F|` is below ``FORCE_RTOL |F| + FORCE_TOL_N``.  A corner with a
top mount always iterates (its :math:`V_{1,ii} \approx -1/c_b`, so the loop gain
:math:`c/c_b` of an explicit coupling would exceed 1 for a damper stiffer than the mount
damping); a corner without one iterates only when its loop gain
:math:`\hat c |V_{1,ii}|` exceeds ``EXPLICIT_GAIN``, else one damper step is taken.  Post
inputs are displacement with a consistent velocity, never acceleration alone.  The
master is a Python loop over communication steps (a handful of small matrix products per
step); the dampers' own stiff integration runs in C.

**Equilibrium first.**  Before the excitation, the static equilibrium with the dampers'
gas forces is solved (:math:`K q = B_F F_{gas}(x_d(q))`, fixed point on the gas force);
the run starts there, at rest, with each damper initialised at its own equilibrium, so
there is no start-up transient ("built-in wave", thesis 5.2.4).

With a top mount, the damper sees :math:`\dot x_d = i_d \dot s - \dot\delta`; with the
implicit coupling the series element is stable for any damper rate (docs/rig.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .comfort import compare_bands, metrics, spectra, transmissibility
from .coupling import make_couplings
from .definition import CORNERS, G, RigError, Vehicle

__all__ = [
    "RigResult",
    "discretise",
    "equilibrium",
    "excited_band",
    "simulate",
    "run",
    "transmissibility_curves",
    "write",
]


@dataclass
class RigResult:
    """Time histories and figures of one rig run.

    Attributes (arrays over time, corner columns in :data:`CORNERS` order)
    ----------
    t : (n,) s
    r, rd : (n, nc) post displacement (m) and velocity (m/s)
    q, qd, qdd : (n, nq) generalised displacements (from the design position), velocities,
        accelerations: body ``z`` (m), ``theta``, ``phi`` (rad) for the full vehicle, then
        the wheels (m)
    x_d, v_d, F : (n, nc) damper extension (m), velocity (m/s), force (N, + tension)
    tyre_load : (n, nc) tyre force (N, + compression), static included; 0 while airborne
    contact : (n, nc) bool, the tyre on its post over the step from each sample
    stop_state : (n, nc) int, -m past the m-th breakpoint of the bump stop, +m of the rebound stop, 0 free
    F_stop : (n, nc) end-stop force (N, + tension), in parallel with ``F``
    damper_calls_per_step : float, damper steps taken per communication step (implicit coupling)
    static_tyre_load_N : (nc,)
    equilibrium : dict
    metrics : dict (see :func:`metrics`)
    input_meta : dict, the post input's ``meta`` (a sweep's ``f_start_hz``, ``f_end_hz``)
    tables : dict, corner name -> the force-velocity table of an ``fvc`` coupling
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    x_d: np.ndarray
    v_d: np.ndarray
    F: np.ndarray
    tyre_load: np.ndarray
    static_tyre_load_N: np.ndarray
    equilibrium: dict
    vehicle: Vehicle
    coupling: str
    comm_step_s: float
    input_name: str
    wall_time_s: float
    q_eq: np.ndarray = None
    contact: np.ndarray = None
    stop_state: np.ndarray = None
    F_stop: np.ndarray = None
    damper_calls_per_step: float = 1.0
    switch_events: int = 0
    metrics: dict = field(default_factory=dict)
    input_meta: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)

    @property
    def body_acceleration(self):
        """Body heave acceleration at the centre of gravity, m/s^2."""
        return self.qdd[:, 0]

    @property
    def corner_names(self):
        return [c.name for c in self.vehicle.corners]

    def post_relative(self):
        """Wheel and body-corner displacement relative to their posts (m), ``(wheel, body)``."""
        m = self.vehicle.matrices()
        nb = m["nb"]
        body = self.q[:, :nb] @ m["T"].T
        return self.q[:, nb:] - self.r, body - self.r


def _expm_taylor(Z):
    r"""Matrix exponential by scaling and squaring a Taylor series (for the short split
    steps at a switch: cheaper than scipy's Pade 13 on these small matrices).

    :math:`e^Z = (e^{Z/2^s})^{2^s}` with :math:`\|Z/2^s\|_1 \le 1/4` and 14 terms, whose
    truncation error :math:`0.25^{15}/15! \approx 10^{-21}` is below round-off.
    """
    nrm = float(np.max(np.sum(np.abs(Z), axis=0)))
    sq = max(0, math.ceil(math.log2(nrm / 0.25))) if nrm > 0.25 else 0
    Zs = Z / 2.0**sq
    E = np.eye(Z.shape[0])
    term = np.eye(Z.shape[0])
    for j in range(1, 15):
        term = term @ Zs / j
        E = E + term
    for _ in range(sq):
        E = E @ E
    return E


def discretise(A, B, h, expm=None):
    r"""Exact first-order-hold discretisation: ``X1 = Phi X0 + G0 u0 + G1 (u1 - u0)``.

    ``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])`` has the blocks
    :math:`[\Phi, \Gamma_0, \Gamma_1]` in its first block row (``scipy.linalg.expm``
    unless another ``expm`` is given).
    """
    if expm is None:
        from scipy.linalg import expm

    n, m = B.shape
    Z = np.zeros((n + 2 * m, n + 2 * m))
    Z[:n, :n] = A * h
    Z[:n, n : n + m] = B * h
    Z[n : n + m, n + m :] = np.eye(m)
    E = expm(Z)
    return E[:n, :n], E[:n, n : n + m], E[:n, n + m :]


def equilibrium(vehicle: Vehicle, couplings, r0=None, iterations=30):
    r"""Static equilibrium with the dampers' static (gas) forces and their end stops.

    Solves :math:`K q = B_F (F_{st}(x_d) + F_{stop}(x_d)) + B_r r_0` with
    :math:`x_d = x_{d0} + i_d s(q) - \delta` and the top-mount deflection
    :math:`\delta = (F_{st} + F_{stop})/k_b`.  The stops are linear once it is known
    which of them touch, so each iteration is one linear solve in :math:`(q, x_d)` with the
    gas force of the last iterate (the gas spring is far softer than the suspension) and
    the stops that touched there; it ends when neither changes.

    Returns
    -------
    q : ndarray (nq,)
    delta : ndarray (n_mount,)
    F : ndarray (nc,) static damper forces (gas), N
    x_d : ndarray (nc,) damper extensions, m
    """
    m = vehicle.matrices()
    nc, nb, nq = m["nc"], m["nb"], m["nq"]
    cs = vehicle.corners
    xd0 = np.array([c.damper_static_extension_m for c in cs])
    r0 = np.zeros(nc) if r0 is None else np.asarray(r0, float)
    Br = np.zeros((nq, nc))
    Br[nb:, :] = np.diag(m["kt"])
    S = np.hstack([m["T"], -np.eye(nc)])
    inv_kb = np.zeros(nc)
    for i in m["mount"]:
        inv_kb[i] = 1.0 / cs[i].top_mount_stiffness_N_m
    x = xd0.copy()
    F = np.array([cp.static_force(xi) for cp, xi in zip(couplings, x)])
    state = [cp.stops.state(xi) for cp, xi in zip(couplings, x)]
    q = np.zeros(nq)
    for _ in range(iterations):
        ks = np.zeros(nc)
        xs = np.zeros(nc)
        for i, cp in enumerate(couplings):
            ks[i], xs[i] = cp.stops.engaged(state[i])
        Mx = np.zeros((nq + nc, nq + nc))
        rhs = np.zeros(nq + nc)
        Mx[:nq, :nq] = m["K"]
        Mx[:nq, nq:] = -m["BF"] * ks
        rhs[:nq] = m["BF"] @ (F - ks * xs) + Br @ r0
        Mx[nq:, :nq] = -m["mr"][:, None] * S
        Mx[nq:, nq:] = np.diag(1.0 + ks * inv_kb)
        rhs[nq:] = xd0 - inv_kb * (F - ks * xs)
        y = np.linalg.solve(Mx, rhs)
        q, x = y[:nq], y[nq:]
        Fn = np.array([cp.static_force(xi) for cp, xi in zip(couplings, x)])
        new_state = [cp.stops.state(xi) for cp, xi in zip(couplings, x)]
        done = np.max(np.abs(Fn - F)) < 1e-6 and new_state == state
        F, state = Fn, new_state
        if done:
            break
    F_stop = np.array([float(cp.stops.force(xi)) for cp, xi in zip(couplings, x)])
    delta = (F + F_stop) * inv_kb
    return q, delta[m["mount"]], F, x


def _mode_system(A, B, h, m, Cx, xd0, static_tyre, stops, contact, stop_state):
    r"""The vehicle of one contact pattern, discretised (see the module docstring).

    An airborne tyre (``contact[i]`` false) carries no force: its spring and damper rows
    are removed and the constant input (last column of ``B``) carries
    :math:`-F_{tyre,static}` instead, so the dynamic tyre force is :math:`-F_{static}` and
    the total zero.  A touching stop :math:`F = k (x_d - x_s)` acts like a damper force
    that is linear in the state: :math:`A \mathrel{+}= k\,b_F C_x`,
    :math:`B_1 \mathrel{+}= k (x_{d0} - x_s) b_F`.
    """
    nc, nb, nq = m["nc"], m["nb"], m["nq"]
    A = A.copy()
    B = B.copy()
    for i in range(nc):
        row = nq + nb + i
        mu = m["M"][nb + i, nb + i]
        if not contact[i]:
            A[row, nb + i] += m["kt"][i] / mu
            A[row, nq + nb + i] += m["ct"][i] / mu
            B[row, i] = 0.0
            B[row, nc + i] = 0.0
            B[row, -1] -= static_tyre[i] / mu
        if stop_state[i]:
            k, xs = stops[i].engaged(stop_state[i])
            bF = B[:, 2 * nc + i].copy()
            A += k * np.outer(bF, Cx[i])
            B[:, -1] += k * (xd0[i] - xs) * bF
    Phi, G0, G1 = discretise(A, B, h)
    Fc = slice(2 * nc, 3 * nc)
    GF = G1[:, Fc]
    CxA, CxB = Cx @ A, Cx @ B
    return dict(
        A=A,
        B=B,
        Phi=Phi,
        Gd=G0 - G1,
        G1=G1,
        GF=GF,
        CxA=CxA,
        CxB=CxB,
        V1=CxA @ GF + CxB[:, Fc],  # end velocity of the dampers per N of end force
        X1=Cx @ GF,  # end extension per N of end force
    )


def _trial(steps, which, Fg, implicit, t1, h, xdam, vdam, adam, V0, V1, x0e, X1):
    r"""Step the dampers ``which`` to ``t1``; the ``implicit`` ones for assumed end forces ``Fg``.

    The end velocity and extension are affine in the end force,
    :math:`v_e = V_0 + V_1 F_g`, :math:`x_e = x_{0e} + X_1 F_g`; an implicit damper is
    driven linearly from ``(xdam, vdam)`` to them, the others with the slopes at the
    start (``vdam``, ``adam``: one explicit step).  Returns ``(v_e, [D_i])``.
    """
    ve = V0 + V1 @ Fg
    xe = x0e + X1 @ Fg
    return ve, [
        steps[i](t1, h, xdam[i], (xe[i] - xdam[i]) / h, vdam[i], (ve[i] - vdam[i]) / h)
        if implicit[i]
        else steps[i](t1, h, xdam[i], vdam[i], vdam[i], adam[i])
        for i in which
    ]


#: the implicit coupling: a step's force is accepted when the damper velocity it still
#: leaves unmatched, times the tangent damping, is below this share of the force + FORCE_TOL_N
FORCE_RTOL = 1e-4
FORCE_TOL_N = 0.01
MAX_ITERATIONS = 12
#: explicit (one damper step) where the loop gain c |dv_end/dF| stays below this
EXPLICIT_GAIN = 0.25


def simulate(vehicle: Vehicle, couplings, inp, comm_step_s=1e-3, progress=False) -> RigResult:
    """Run the rig: vehicle + dampers + post input (see the module docstring for the scheme).

    Parameters
    ----------
    vehicle : Vehicle
    couplings : list
        One per corner (:func:`make_couplings`, or the classes directly).
    inp : damperlab.vehicle.road.PostInput
        Post displacement and velocity (the four posts; a quarter car uses the column of
        its corner).
    comm_step_s : float
        Communication step, s; the input is linearly interpolated onto its grid.
    progress : bool
        A progress bar with total and ETA on stderr when it is a terminal.

    Returns
    -------
    RigResult, with :func:`metrics` filled in.

    Raises
    ------
    RigError
        A damper beyond its stroke (past its stops, or without stops), or a failed damper step.
    """
    from .._core import CoreError

    h = float(comm_step_s)
    if not (h > 0 and math.isfinite(h)):
        raise RigError(f"comm_step_s must be positive, got {comm_step_s!r}")
    cs = vehicle.corners
    nc = len(cs)
    if len(couplings) != nc:
        raise RigError(f"{len(couplings)} dampers for {nc} corners")
    col = [CORNERS.index(c.name) for c in cs]
    t_in = inp.t - inp.t[0]
    N = int(math.floor(t_in[-1] / h + 1e-9)) + 1
    t = np.arange(N) * h
    r = np.stack([np.interp(t, t_in, inp.r[:, j]) for j in col], axis=1)
    rd = np.stack([np.interp(t, t_in, inp.rd[:, j]) for j in col], axis=1)

    m = vehicle.matrices()
    A, T, nb, nq, mount = m["A"], m["T"], m["nb"], m["nq"], m["mount"]
    B = np.hstack([m["B"], np.zeros((A.shape[0], 1))])  # inputs u = (r, r', F, 1)
    mr, kt, ct = m["mr"], m["kt"], m["ct"]
    n = A.shape[0]
    q_eq, d_eq, F_eq, xd_eq = equilibrium(vehicle, couplings, r[0])
    X = np.zeros(n)
    X[:nq] = q_eq
    X[2 * nq :] = d_eq
    xd0 = np.array([c.damper_static_extension_m for c in cs])
    # damper extension from X:  x_d = xd0 + Cx X (mount: minus delta); velocity v_d = Cx Xdot
    S = np.zeros((nc, n))
    S[:, :nb] = T
    S[:, nb:nq] = -np.eye(nc)
    Cx = np.zeros((nc, n))
    Cx[:, :nq] = mr[:, None] * S[:, :nq]
    Cv = np.zeros((nc, n))
    Cv[:, nq : 2 * nq] = Cx[:, :nq]  # picks the accelerations: the slope of the rigid part of v_d
    for k, i in enumerate(mount):
        Cx[i, 2 * nq + k] = -1.0
    x_lo = np.array([cp.x_min for cp in couplings])
    x_hi = np.array([cp.x_max for cp in couplings])
    stops = [cp.stops for cp in couplings]
    static_tyre = np.array([c.static_body_load_N + c.unsprung_mass_kg * G for c in cs])
    static_tyre_eq = static_tyre + kt * (r[0] - q_eq[nb:])
    systems: dict = {}

    # the switching functions g = Sg X + Su u + g_const: tyre loads, then the clearance to each
    # breakpoint of each stop (a linear stop has one, its touch point; no stop, none)
    rows = [(i, -1, xj) for i, st in enumerate(stops) for xj, _ in st.ramps(-1)]
    rows += [(i, 1, xj) for i, st in enumerate(stops) for xj, _ in st.ramps(1)]
    Sg = np.zeros((nc + len(rows), n))
    Su = np.zeros((nc + len(rows), B.shape[1]))
    g_const = np.zeros(nc + len(rows))
    for i in range(nc):
        Sg[i, nb + i], Sg[i, nq + nb + i] = -kt[i], -ct[i]
        Su[i, i], Su[i, nc + i] = kt[i], ct[i]
    g_const[:nc] = static_tyre
    for r_, (i, end, xj) in enumerate(rows):  # bump: x_d - x_j; rebound: x_j - x_d
        Sg[nc + r_] = -end * Cx[i]
        g_const[nc + r_] = -end * (xd0[i] - xj)
    row_corner = np.array([i for i, _, _ in rows], dtype=int)
    row_end = np.array([end for _, end, _ in rows], dtype=int)

    def switches(X, u):
        """The switching functions at ``(X, u)``."""
        return Sg @ X + Su @ u + g_const

    def stop_states(passed):
        """Each corner's stop state from the breakpoints passed (``g <= 0``)."""
        st = np.zeros(nc, dtype=int)
        np.add.at(st, row_corner[passed], row_end[passed])
        return tuple(int(v) for v in st)

    def system(X, u):
        """The contact pattern at the start of a step, and its discretised vehicle."""
        g = switches(X, u)
        pattern = g > 0
        key = pattern.tobytes()
        if key not in systems:
            contact = tuple(bool(v) for v in pattern[:nc])
            state = stop_states(~pattern[nc:])
            sy = _mode_system(A, B, h, m, Cx, xd0, static_tyre, stops, contact, state)
            sy["pattern"] = (contact, state)
            sy["implicit"] = [
                i for i in range(nc) if i in mount or couplings[i].rate_N_s_m * abs(sy["V1"][i, i]) > EXPLICIT_GAIN
            ]
            sy["implicit_mask"] = [i in sy["implicit"] for i in range(nc)]
            sy["CvA"], sy["CvB"] = Cv @ sy["A"], Cv @ sy["B"]
            sy["index"] = len(systems)
            systems[key] = sy
        return key, systems[key]

    Xs = np.empty((N, n))
    Fs = np.empty((N, nc))
    mode_of = np.zeros(N, dtype=int)
    F = np.array([cp.start(0.0, x) for cp, x in zip(couplings, xd_eq)])
    F_prev = F
    vd_prev = None
    Xs[0] = X
    Fs[0] = F
    U = np.zeros((N, B.shape[1]))  # the inputs of every sample; the forces are filled in as they come
    U[:, :nc], U[:, nc : 2 * nc], U[:, -1] = r, rd, 1.0
    U[0, 2 * nc : 3 * nc] = F
    u = U[0]
    fin = np.isfinite(x_lo) & np.isfinite(x_hi)  # the stroke as mid +- half (no limit: half = inf)
    lo_f, hi_f = np.where(fin, x_lo, -1.0), np.where(fin, x_hi, 1.0)
    mid = (lo_f + hi_f) / 2
    half = np.where(fin, (hi_f - lo_f) / 2, np.inf)
    if not np.all(fin | (np.isinf(x_lo) & np.isinf(x_hi))):
        raise RigError("a damper with a one-sided stroke: give both x_min and x_max, or neither")
    steps = [cp.step for cp in couplings]
    c_hat = np.array([max(cp.rate_N_s_m, 1.0) for cp in couplings])  # tangent damping, secant-updated
    n_calls = 0
    n_events = 0
    t0w = time.perf_counter()
    from ..progress import bar as progress_bar

    shown = progress_bar(N - 1, f"rig {couplings[0].name}" if couplings else "rig", unit="step", enabled=progress)
    every = max(1, (N - 1) // 200)  # update the bar ~200 times, not once a step
    k = 0
    try:
        key, sy = system(X, u)
        for k in range(N - 1):
            if k % every == 0 and k:
                shown.update(every)
            mode_of[k] = sy["index"]
            xdam = xd0 + Cx @ X
            vdam = sy["CxA"] @ X + sy["CxB"] @ u
            adam = sy["CvA"] @ X + sy["CvB"] @ u  # slope of the rigid part of v_d
            if mount and vd_prev is not None:  # with a mount, by a backward difference
                adam[mount] = (vdam[mount] - vd_prev[mount]) / h
            vd_prev = vdam
            if (np.abs(xdam - mid) - half).max() > 0:
                i = int(np.argmax((xdam < x_lo) | (xdam > x_hi)))
                what = (
                    "stiffen or move its end stops ([stops] in the damper definition)"
                    if stops[i].present
                    else "give the damper end stops ([stops] in the damper definition)"
                )
                raise RigError(
                    f"damper at corner {cs[i].name} reached the end of its stroke at t = {t[k]:.3f} s "
                    f"(extension {xdam[i] * 1e3:.1f} mm, stroke [{x_lo[i] * 1e3:.1f}, "
                    f"{x_hi[i] * 1e3:.1f}] mm): reduce the excitation, or {what}"
                )
            t1 = t[k + 1]
            u1 = U[k + 1]  # its forces are still 0
            Xb = sy["Phi"] @ X + sy["Gd"] @ u + sy["G1"] @ u1  # the end state without the end force
            V0 = sy["CxA"] @ Xb + sy["CxB"] @ u1
            x0e = xd0 + Cx @ Xb
            V1, X1 = sy["V1"], sy["X1"]
            implicit = sy["implicit"]
            for i in implicit:
                couplings[i].save()

            ends = (sy["implicit_mask"], t1, h, xdam, vdam, adam, V0, V1, x0e, X1)
            Fg = 2.0 * F - F_prev  # the guess of the end force: extrapolated from the last two
            ve, D = _trial(steps, range(nc), Fg, *ends)
            D = np.array(D)
            n_calls += nc
            for i in implicit:
                Fi, Di, vi = Fg[i], D[i], ve[i]
                for _ in range(MAX_ITERATIONS):
                    g = c_hat[i] * V1[i, i]  # dD/dF through the end velocity
                    dF = (Di - Fi) / (1.0 - g) if g < 0.5 else Di - Fi
                    if abs(g * dF) <= FORCE_RTOL * abs(Di) + FORCE_TOL_N:
                        break
                    couplings[i].restore()
                    Fn = Fg.copy()
                    Fn[i] = Fi + dF
                    ven, (Dn,) = _trial(steps, (i,), Fn, *ends)
                    n_calls += 1
                    if abs(ven[i] - vi) > 1e-12:
                        cs_ = (Dn - Di) / (ven[i] - vi)
                        if cs_ > 0:
                            c_hat[i] = cs_
                    Fi, Di, vi = Fn[i], Dn, ven[i]
                D[i] = Di
            F1 = D
            u1[2 * nc : 3 * nc] = F1
            X1_ = Xb + sy["GF"] @ F1
            if not math.isfinite(X1_.sum()):
                raise RigError(f"the rig state became non-finite at t = {t1:.3f} s (reduce comm_step_s)")
            key1, sy1 = system(X1_, u1)
            if key1 != key:  # a tyre or a stop switched within the step: locate it, split the step
                g0, g1 = switches(X, u), switches(X1_, u1)
                ch = (g0 > 0) != (g1 > 0)
                theta = float(np.clip(np.min(g0[ch] / (g0[ch] - g1[ch])), 1e-6, 1 - 1e-6)) if ch.any() else 1.0
                uth = u + theta * (u1 - u)
                P_, G0_, G1_ = discretise(sy["A"], sy["B"], theta * h, expm=_expm_taylor)
                Xth = P_ @ X + (G0_ - G1_) @ u + G1_ @ uth
                P_, G0_, G1_ = discretise(sy1["A"], sy1["B"], (1 - theta) * h, expm=_expm_taylor)
                X1_ = P_ @ Xth + (G0_ - G1_) @ uth + G1_ @ u1
                n_events += 1
            X = X1_
            u = u1
            key, sy = key1, sy1
            F_prev, F = F, F1
            Xs[k + 1] = X
            Fs[k + 1] = F1
        mode_of[N - 1] = sy["index"]
        shown.update((N - 1) - ((N - 2) // every) * every if N > 1 else 0)  # the last partial chunk
        shown.refresh()  # draw the finished count and rate once, however fast the run was
    except CoreError as exc:
        raise RigError(f"damper step failed at t = {t[k]:.3f} s: {exc}") from None
    finally:
        shown.close()
        for cp in couplings:
            cp.close()
    wall = time.perf_counter() - t0w
    Xd = np.empty_like(Xs)
    by_index = {sy["index"]: (key, sy) for key, sy in systems.items()}
    contact = np.ones((N, nc), dtype=bool)
    stop_state = np.zeros((N, nc), dtype=int)
    for idx, (_key, sy) in by_index.items():
        sel = mode_of == idx
        Xd[sel] = Xs[sel] @ sy["A"].T + U[sel] @ sy["B"].T
        contact[sel] = sy["pattern"][0]
        stop_state[sel] = sy["pattern"][1]
    q, qd, qdd = Xs[:, :nq], Xs[:, nq : 2 * nq], Xd[:, nq : 2 * nq]
    x_d = xd0 + Xs @ Cx.T
    v_d = Xd @ Cx.T
    w, wdot = q[:, nb:], qd[:, nb:]
    tyre = np.where(contact, static_tyre + kt * (r - w) + ct * (rd - wdot), 0.0)
    F_stop = np.zeros((N, nc))
    for i, st in enumerate(stops):
        for state in np.unique(stop_state[:, i]):
            ks, xs = st.engaged(int(state))
            sel = stop_state[:, i] == state
            F_stop[sel, i] = ks * (x_d[sel, i] - xs)
    res = RigResult(
        t,
        r,
        rd,
        q,
        qd,
        qdd,
        x_d,
        v_d,
        Fs,
        tyre,
        static_tyre_eq,
        dict(
            q_m=q_eq.tolist(),
            damper_extension_mm=(xd_eq * 1e3).tolist(),
            damper_static_force_N=F_eq.tolist(),
            body_rise_from_gas_mm=float(q_eq[0] * 1e3),
        ),
        vehicle,
        couplings[0].name if couplings else "",
        h,
        inp.name,
        wall,
        q_eq,
        input_meta=dict(getattr(inp, "meta", None) or {}),
        tables={c.name: cp.fvc for c, cp in zip(cs, couplings) if getattr(cp, "fvc", None) is not None},
        contact=contact,
        stop_state=stop_state,
        F_stop=F_stop,
        damper_calls_per_step=n_calls / max(N - 1, 1),
        switch_events=n_events,
    )
    res.metrics = metrics(res)
    return res


def run(
    vehicle,
    dampers,
    inp,
    coupling="native",
    comm_step_ms=1.0,
    input_derivatives=True,
    fmu_dir=None,
    linear_rate_N_s_m=None,
    progress=False,
) -> RigResult:
    """Convenience: build the couplings and :func:`simulate`.

    Examples
    --------
    >>> from damperlab import vehicle
    >>> from damperlab.vehicle import road
    >>> from damperlab.model import Damper
    >>> car = vehicle.Vehicle.load("vehicles/passenger_car.toml")            # doctest: +SKIP
    >>> res = vehicle.run(car, [Damper.load("damper_a"), Damper.load("damper_b")],
    ...                   road.iso8608("C", 20.0, 5.0), coupling="fvc")      # doctest: +SKIP
    """
    if not isinstance(vehicle, Vehicle):
        vehicle = Vehicle.load(vehicle)
    h = float(comm_step_ms) * 1e-3
    cps = make_couplings(dampers, coupling, vehicle, h, input_derivatives, fmu_dir, linear_rate_N_s_m)
    res = simulate(vehicle, cps, inp, h, progress=progress)
    res.metrics["input_derivatives"] = bool(input_derivatives) if coupling == "fmu" else None
    return res


def excited_band(res: RigResult) -> tuple[float, float] | None:
    """The frequency band a sweep input excites, ``(f_lo, f_hi)`` Hz, or None for other inputs.

    From the input's ``f_start_hz`` and ``f_end_hz`` (either order); outside it the
    post moves too little for a transmissibility to mean anything.
    """
    m = res.input_meta
    if "f_start_hz" in m and "f_end_hz" in m:
        f = sorted((float(m["f_start_hz"]), float(m["f_end_hz"])))
        return f[0], f[1]
    return None


def transmissibility_curves(results: dict, corner="RL") -> dict | None:
    """Each run's transmissibility at ``corner`` over the reference run's excited band
    (:func:`excited_band`, :func:`damperlab.vehicle.comfort.transmissibility`), or None
    when the input is not a sweep."""
    band = excited_band(next(iter(results.values())))
    if band is None:
        return None
    return {lab: transmissibility(r, corner, f_lo=band[0], f_hi=band[1]) for lab, r in results.items()}


def write(results: dict, out_dir, title=None, corner="RL", dampers=(), force=False, attach=()):
    """Figures, ``summary.json`` and a side-by-side ``report.html`` for runs keyed by label.

    The first run is the reference; each other run gets a band table against it.
    A sweep input's transmissibility is computed and drawn over the band it
    excites (:func:`excited_band`).  ``dampers`` (:class:`damperlab.Damper`) are
    listed with their parameters.  The files (and copies of the files in ``attach``,
    e.g. the exported FMUs) go into ``out_dir`` through
    :class:`damperlab.outputs.OutputFolder` (command ``rig``): a rerun replaces the last
    rig run's files and drops its stale ones; a folder with files damperlab did not write
    is refused unless ``force`` (they are kept).  Returns the final path of ``report.html``.
    """
    import shutil

    from .. import outputs

    folder = Path(out_dir)
    with outputs.OutputFolder(folder, "rig", force=force) as of:
        for f in attach:
            shutil.copyfile(f, of.stage / Path(f).name)
        _write_files(results, of.stage, title, corner, dampers)
    return folder / "report.html"


def _write_files(results: dict, out: Path, title, corner, dampers=()):
    import json

    from .. import report
    from ..report.plot import interactive as ia
    from ..report.plot import rig as prig

    labels = list(results)
    ref = results[labels[0]]
    figs = [prig.time_histories(results, out / "time_histories.png", corner)]
    views = [("time histories", ia.embed(ia.rig_time_histories(results, corner)))]
    curves = transmissibility_curves(results, corner)
    if curves is not None:
        figs.append(prig.transmissibility(curves, out / "transmissibility.png", corner))
        views.append(("transmissibility", ia.embed(ia.rig_transmissibility(curves, corner))))
    spec = {lab: spectra(r, corner) for lab, r in results.items()}
    figs.append(prig.spectra(spec, out / "spectra.png", corner))
    views.append(("spectra", ia.embed(ia.rig_spectra(spec, corner))))
    bands = {lab: compare_bands(ref, results[lab], corner) for lab in labels[1:]}
    summary = {lab: r.metrics for lab, r in results.items()}
    summary["bands_vs_" + labels[0]] = bands
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    import html as _h

    rows = []
    keys = [
        ("body accel RMS (m/s2)", lambda m: m["body_acceleration_rms_m_s2"], "{:.3f}"),
        ("Wk-weighted RMS (m/s2)", lambda m: m["body_acceleration_weighted_rms_m_s2"], "{:.3f}"),
    ]
    for c in ref.corner_names:
        keys.append((f"dyn. wheel load {c} (rel. RMS)", lambda m, c=c: m["dynamic_wheel_load_rel_rms"][c], "{:.3f}"))
    for c in ref.corner_names:
        keys.append((f"damper travel {c} (mm)", lambda m, c=c: m["damper_travel_range_mm"][c], "{:.1f}"))
    keys.append(("wall time (s)", lambda m: m["wall_time_s"], "{:.2f}"))
    head = "<tr><th>figure</th>" + "".join(f"<th>{_h.escape(lab)}</th>" for lab in labels) + "</tr>"
    for name, get, fmt in keys:
        rows.append(
            f"<tr><td>{_h.escape(name)}</td>"
            + "".join(f"<td>{fmt.format(get(results[lab].metrics))}</td>" for lab in labels)
            + "</tr>"
        )
    text = (
        f"<p>Vehicle <b>{_h.escape(ref.vehicle.name)}</b> ({ref.vehicle.kind}), input "
        f"<code>{_h.escape(report.strip_paths(ref.input_name))}</code>, communication step {ref.comm_step_s * 1e3:g} ms. "
        "Static equilibrium with the dampers' gas forces solved first (body rise "
        f"{ref.equilibrium['body_rise_from_gas_mm']:.2f} mm). Comfort: RMS and ISO 2631-1 Wk-weighted heave "
        "acceleration; road holding: RMS dynamic wheel load over static load.</p>"
        f"<table>{head}{''.join(rows)}</table>"
    )
    sections = [("Summary", text)]
    for lab, rows_b in bands.items():
        th = (
            "<tr><th>output</th><th>band (Hz)</th><th>"
            + _h.escape(labels[0])
            + "</th><th>"
            + _h.escape(lab)
            + "</th><th>difference (%)</th></tr>"
        )
        tr = "".join(
            f"<tr><td>{_h.escape(rw['output'])}</td><td>{rw['band_hz'][0]:g}-{rw['band_hz'][1]:g}</td>"
            f"<td>{rw['a']:.4g}</td><td>{rw['b']:.4g}</td><td>{rw['diff_pct']:+.1f}</td></tr>"
            for rw in rows_b
        )
        sections.append((f"Where {lab} differs from {labels[0]} (band RMS)", f"<table>{th}{tr}</table>"))
    sections += views
    for lab, r in results.items():
        corners: dict = {}  # one table per FVC, with the corners that share it
        for c, fv in r.tables.items():
            corners.setdefault(id(fv), (fv, []))[1].append(c)
        for fv, cs in corners.values():
            sections.append(
                (f"FVC of {lab}, {'corners' if len(cs) > 1 else 'corner'} {', '.join(cs)}", report.fvc_table(fv))
            )
    seen = set()
    for d in dampers:
        if d.name not in seen:
            seen.add(d.name)
            sections.append((f"Parameters of {d.name}", report.parameters(d.definition)))
    name = report.strip_paths(ref.input_name)
    path = out / "report.html"
    path.write_text(report.page(title or f"damperlab rig: {ref.vehicle.name}, {name}", sections))
    return path
