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

**Coupling (Gauss-Seidel).**  At :math:`t_n` each damper gets its extension, velocity
and their slopes (velocity and acceleration, from :math:`\dot X_n = A X_n + B u_n`), is
advanced to :math:`t_{n+1}` (native core: linearly extrapolated inputs; FMU:
``fmi2SetRealInputDerivatives``; table and linear: evaluated at the extrapolated
velocity) and returns :math:`F_{n+1}`; then the vehicle is advanced with the force
interpolated between :math:`F_n` and :math:`F_{n+1}`.  Post inputs are displacement with
a consistent velocity, never acceleration alone.  The master is a Python loop over
communication steps (a handful of small matrix products per step); the dampers' own
stiff integration runs in C.

**Equilibrium first.**  Before the excitation, the static equilibrium with the dampers'
gas forces is solved (:math:`K q = B_F F_{gas}(x_d(q))`, fixed point on the gas force);
the run starts there, at rest, with each damper initialised at its own equilibrium, so
there is no start-up transient ("built-in wave", thesis 5.2.4).

With a top mount, the damper sees :math:`\dot x_d = i_d \dot s - \dot\delta`; the explicit
coupling of the massless mount is stable when the mount damping :math:`c_b` exceeds the
damper's local slope :math:`\partial F/\partial v` (see docs/rig.md).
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

__all__ = ["RigResult", "discretise", "equilibrium", "simulate", "run", "write"]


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
    tyre_load : (n, nc) tyre force (N, + compression), static included
    static_tyre_load_N : (nc,)
    equilibrium : dict
    metrics : dict (see :func:`metrics`)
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
    metrics: dict = field(default_factory=dict)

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


def discretise(A, B, h):
    r"""Exact first-order-hold discretisation: ``X1 = Phi X0 + G0 u0 + G1 (u1 - u0)``.

    ``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])`` has the blocks
    :math:`[\Phi, \Gamma_0, \Gamma_1]` in its first block row.
    """
    from scipy.linalg import expm

    n, m = B.shape
    Z = np.zeros((n + 2 * m, n + 2 * m))
    Z[:n, :n] = A * h
    Z[:n, n : n + m] = B * h
    Z[n : n + m, n + m :] = np.eye(m)
    E = expm(Z)
    return E[:n, :n], E[:n, n : n + m], E[:n, n + m :]


def equilibrium(vehicle: Vehicle, couplings, r0=None, iterations=20):
    r"""Static equilibrium with the dampers' static (gas) forces.

    Solves :math:`K q = B_F F_{st}(x_d(q)) + B_r r_0` by fixed-point iteration on the
    static force (the gas spring is far softer than the suspension), then the top-mount
    deflection :math:`\delta = F_{st}/k_b`.

    Returns
    -------
    q : ndarray (nq,)
    delta : ndarray (n_mount,)
    F : ndarray (nc,) static damper forces, N
    x_d : ndarray (nc,) damper extensions, m
    """
    m = vehicle.matrices()
    nc, nb = m["nc"], m["nb"]
    cs = vehicle.corners
    xd0 = np.array([c.damper_static_extension_m for c in cs])
    r0 = np.zeros(nc) if r0 is None else np.asarray(r0, float)
    Br = np.zeros((m["nq"], nc))
    Br[nb:, :] = np.diag(m["kt"])
    kb = np.array([cs[i].top_mount_stiffness_N_m for i in m["mount"]])
    F = np.array([cp.static_force(x) for cp, x in zip(couplings, xd0)])
    q = np.zeros(m["nq"])
    for _ in range(iterations):
        q = np.linalg.solve(m["K"], m["BF"] @ F + Br @ r0)
        s = m["T"] @ q[:nb] - q[nb:]
        delta = np.zeros(nc)
        delta[m["mount"]] = F[m["mount"]] / kb if m["mount"] else 0.0
        xd = xd0 + m["mr"] * s - delta
        Fn = np.array([cp.static_force(x) for cp, x in zip(couplings, xd)])
        if np.max(np.abs(Fn - F)) < 1e-6:
            F = Fn
            break
        F = Fn
    return q, delta[m["mount"]], F, xd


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

    Returns
    -------
    RigResult, with :func:`metrics` filled in.

    Raises
    ------
    RigError
        A damper beyond its stroke, or a failed damper step.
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
    A, B, T, nb, nq, mount = m["A"], m["B"], m["T"], m["nb"], m["nq"], m["mount"]
    mr = m["mr"]
    n = A.shape[0]
    Phi, G0, G1 = discretise(A, B, h)
    Gd = G0 - G1  # X1 = Phi X0 + Gd u0 + G1 u1
    q_eq, d_eq, F_eq, xd_eq = equilibrium(vehicle, couplings, r[0])
    X = np.zeros(n)
    X[:nq] = q_eq
    X[2 * nq :] = d_eq
    xd0 = np.array([c.damper_static_extension_m for c in cs])
    # damper extension, velocity from X:  x_d = xd0 + Cx X,  v_d = Cx Xdot (mount: minus delta)
    S = np.zeros((nc, n))
    S[:, :nb] = T
    S[:, nb:nq] = -np.eye(nc)
    Cx = np.zeros((nc, n))
    Cx[:, :nq] = mr[:, None] * S[:, :nq]
    Cv = np.zeros((nc, n))
    Cv[:, nq : 2 * nq] = Cx[:, :nq]
    for k, i in enumerate(mount):
        Cx[i, 2 * nq + k] = -1.0
    CxA = Cx @ A  # v_d = Cx (A X + B u)
    CxB = Cx @ B
    CvA = Cv @ A  # slope of the rigid part of v_d (mount rate term added below)
    CvB = Cv @ B
    x_lo = np.array([cp.x_min for cp in couplings])
    x_hi = np.array([cp.x_max for cp in couplings])

    Xs = np.empty((N, n))
    Fs = np.empty((N, nc))
    F = np.array([cp.start(0.0, x) for cp, x in zip(couplings, xd_eq)])
    Xs[0] = X
    Fs[0] = F
    u = np.concatenate([r[0], rd[0], F])
    vd_prev = None
    steps = [cp.step for cp in couplings]
    t0w = time.perf_counter()
    from ..progress import bar as progress_bar

    shown = progress_bar(N - 1, "rig", unit="step", enabled=progress)
    every = max(1, (N - 1) // 200)  # update the bar ~200 times, not once a step
    try:
        for k in range(N - 1):
            if k % every == 0 and k:
                shown.update(every)
            xdam = xd0 + Cx @ X
            vdam = CxA @ X + CxB @ u
            adam = CvA @ X + CvB @ u
            if mount and vd_prev is not None:  # with a mount, the slope of v_d by a backward difference
                adam[mount] = (vdam[mount] - vd_prev[mount]) / h
            if np.any(xdam < x_lo) or np.any(xdam > x_hi):
                i = int(np.argmax((xdam < x_lo) | (xdam > x_hi)))
                raise RigError(
                    f"damper at corner {cs[i].name} reached the end of its stroke at t = {t[k]:.3f} s "
                    f"(extension {xdam[i] * 1e3:.1f} mm, stroke [{x_lo[i] * 1e3:.1f}, "
                    f"{x_hi[i] * 1e3:.1f}] mm): reduce the excitation; end stops are not modelled"
                )
            t1 = t[k + 1]
            Fn = np.array([st(t1, h, xdam[i], vdam[i], vdam[i], adam[i]) for i, st in enumerate(steps)])
            u1 = np.concatenate([r[k + 1], rd[k + 1], Fn])
            X = Phi @ X + Gd @ u + G1 @ u1
            u = u1
            vd_prev = vdam
            Xs[k + 1] = X
            Fs[k + 1] = Fn
            if not np.all(np.isfinite(X)):
                raise RigError(
                    f"the rig state became non-finite at t = {t1:.3f} s (unstable coupling: "
                    "reduce comm_step_s, or raise the top-mount damping)"
                )
    except CoreError as exc:
        raise RigError(f"damper step failed at t = {t[k]:.3f} s: {exc}") from None
    finally:
        shown.close()
        for cp in couplings:
            cp.close()
    wall = time.perf_counter() - t0w
    U = np.concatenate([r, rd, Fs], axis=1)
    Xd = Xs @ A.T + U @ B.T
    q, qd, qdd = Xs[:, :nq], Xs[:, nq : 2 * nq], Xd[:, nq : 2 * nq]
    x_d = xd0 + Xs @ Cx.T
    v_d = Xd @ Cx.T
    w, wdot = q[:, nb:], qd[:, nb:]
    static_tyre = np.array([c.static_body_load_N + c.unsprung_mass_kg * G for c in cs])
    tyre = static_tyre + m["kt"] * (r - w) + m["ct"] * (rd - wdot)
    static_tyre_eq = static_tyre + m["kt"] * (r[0] - q_eq[nb:])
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


def write(results: dict, out_dir, title=None, corner="RL", force=False, attach=()):
    """Figures, ``summary.json`` and a side-by-side ``report.html`` for runs keyed by label.

    The first run is the reference; each other run gets a band table against it.
    The files (and copies of the files in ``attach``, e.g. the exported FMUs) go
    into ``out_dir`` through :class:`damperlab.outputs.OutputFolder` (command
    ``rig``): a rerun replaces the last rig run's files and drops its stale ones; a
    folder with files damperlab did not write is refused unless ``force`` (they are
    kept).  Returns the final path of ``report.html``.
    """
    import shutil

    from .. import outputs

    folder = Path(out_dir)
    with outputs.OutputFolder(folder, "rig", force=force) as of:
        for f in attach:
            shutil.copyfile(f, of.stage / Path(f).name)
        _write_files(results, of.stage, title, corner)
    return folder / "report.html"


def _write_files(results: dict, out: Path, title, corner):
    import json

    from .. import report
    from ..report.plot import rig as prig

    labels = list(results)
    ref = results[labels[0]]
    figs = [prig.time_histories(results, out / "time_histories.png", corner)]
    if "sweep" in ref.input_name:
        figs.append(
            prig.transmissibility(
                {lab: transmissibility(r, corner) for lab, r in results.items()}, out / "transmissibility.png", corner
            )
        )
    figs.append(prig.spectra({lab: spectra(r, corner) for lab, r in results.items()}, out / "spectra.png", corner))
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
        f"<code>{_h.escape(ref.input_name)}</code>, communication step {ref.comm_step_s * 1e3:g} ms. "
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
    for f in figs:
        sections.append((Path(f).stem.replace("_", " "), report.img(f)))
    path = out / "report.html"
    path.write_text(report.page(title or f"damperlab rig: {ref.vehicle.name}, {ref.input_name}", sections))
    return path
