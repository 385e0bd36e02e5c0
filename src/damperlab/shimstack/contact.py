# SPDX-License-Identifier: Apache-2.0
"""Contact tracing: the lift table of a stack of plates with unilateral contact.

The plates are those of :mod:`.plate` (annular Kirchhoff plates, cubic Hermite
elements on one radial grid shared by all shims).

Loads:

* the pressure drop ``dp`` on the seat-side shim over the port band
  ``[port_inner, port_outer]``;
* the seat, a rigid ring at the seat radius that the first shim cannot pass
  (raised by ``preload_mm`` for a dished seat);
* an optional preloaded coil spring, a ring load with stiffness at its radius
  on the rearmost shim that reaches it;
* an optional rigid stop that limits the lift at the seat to ``max_lift_mm``;
* frictionless unilateral node-to-node contact between shims that are
  neighbours at a radius, with the initial gap equal to the thickness of any
  (crossover) shims between them that do not reach that radius.

The contact problem is a linear complementarity problem (LCP) in the contact
forces, affine in ``dp``.  Between changes of the active set the solution is
exactly linear in ``dp``, so :func:`lift_table` follows ``dp`` from 0 and finds
the next ``dp`` at which a contact force vanishes or a gap closes (parametric
principal pivoting).  The lift at the seat radius is then an exact
piecewise-linear function of ``dp`` for the discretised model.

All quantities inside are SI (m, Pa, N).  See ``docs/shimstack.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .plate import DEFAULT_ELEMENTS, PlateModel, plate_model
from .stack import Stack

__all__ = ["LiftTable", "lift_table", "solve_state"]


def _lcp(G, q, shift=1e-13):
    """Solve ``s = G lam - q >= 0, lam >= 0, lam.s = 0`` for SPD ``G``.

    Equivalent to ``min 1/2 lam^T G lam - q^T lam, lam >= 0``; with
    ``G = L L^T`` this is the non-negative least-squares problem
    ``min ||L^T lam - L^{-1} q||``, solved exactly by Lawson-Hanson NNLS.
    """
    if len(q) == 0:
        return np.zeros(0)
    # scipy is imported where it is used: a cached lift table needs none of it
    from scipy.linalg import cholesky, solve_triangular
    from scipy.linalg.lapack import dpotrf as _dpotrf
    from scipy.linalg.lapack import dtrtrs as _dtrtrs
    from scipy.optimize import nnls

    # the seat and stop rows are +-the same DOF, so G is only semi-definite
    # when a stop exists; a relative 1e-13 shift keeps the factor regular
    eps = shift * float(np.max(np.diag(G)))
    # LAPACK directly (what cholesky / solve_triangular call, without their
    # checks, which cost more than the factorisation of the small rate LCPs)
    Gs = G + eps * np.eye(len(q))
    Lc, info = _dpotrf(Gs, lower=1, clean=1)
    if info != 0:
        Lc = cholesky(Gs, lower=True)  # raises LinAlgError as before
    y, info = _dtrtrs(Lc, q, lower=1)
    if info != 0:  # pragma: no cover - singular factor
        y = solve_triangular(Lc, q, lower=True)
    lam, _ = nnls(Lc.T, y, maxiter=50 * len(q))
    return lam


def _force_scale(stack, dp_Pa: float = 200e5) -> float:
    """A force scale of the stack (N): the port load at ``dp_Pa`` (200 bar unless given),
    ``dp pi (r_po^2 - r_pi^2)``, plus the spring preload."""
    f = dp_Pa * math.pi * (stack.port_outer_radius_m**2 - stack.port_inner_radius_m**2)
    return f + (stack.spring.preload_N if stack.spring is not None else 0.0)


def _lcp_valid(M, lam, q) -> bool:
    """Whether ``lam`` solves the LCP of ``M`` for ``q``: no gap below ``-tol_s``, and no
    constraint that both pushes (``lam > tol_l``) and is open (``s > tol_s``), with
    ``tol_l = 1e-8 F`` and ``tol_s = 1e-8 F G_kk`` for the stack's force scale ``F``."""
    if lam.size == 0:
        return True
    f_ref = _force_scale(M.stack)
    tol_s = 1e-8 * f_ref * np.diag(M.G)
    s = M.G @ lam - q
    return not (np.any(s < -tol_s) or np.any((lam > 1e-8 * f_ref) & (s > tol_s)))


def solve_state(M: PlateModel, dp):
    """Static solution at one ``dp``: returns the extended DOF vector and forces.

    The NNLS answer is checked against the complementarity conditions
    (:func:`_lcp_valid`). On a semi-definite ``G`` (seat and stop rows on one
    DOF) the 1e-13 shift can leave the factor too ill-conditioned for NNLS; the
    solve is then repeated with larger shifts, and a state that never passes is
    an error, never a result.
    """
    q = M.q0 + dp * M.q1
    for shift in (1e-13, 1e-12, 1e-11, 1e-10):
        lam = _lcp(M.G, q, shift)
        if _lcp_valid(M, lam, q):
            break
    else:
        raise RuntimeError(f"shim stack: no valid contact state at dp = {dp / 1e5:.6g} bar")
    w = M.u0 + dp * M.u1 - M.Y @ lam
    return w, lam


# ---------------------------------------------------------------------------
# Lift table
# ---------------------------------------------------------------------------


@dataclass
class LiftTable:
    """Exact piecewise-linear lift ``y(dp)`` at the seat radius.

    Attributes
    ----------
    dp_Pa : ndarray
        Increasing pressure drops, starting at 0 and ending at ``dp_max``.
    lift_m : ndarray
        Lift at the seat radius at ``dp_Pa`` (linear in between).
    breakpoints_Pa : ndarray
        Interior points of ``dp_Pa``: contact-set changes, crack pressure,
        stop reached.
    contact_sets : list of tuple
        Per segment ``[dp_Pa[k], dp_Pa[k+1]]``: sorted pairs ``(i, j)`` of
        shim indices (0 = on the seat, ``count`` expanded) that touch.
    seat_closed, on_stop : ndarray of bool
        Per segment: the stack rests on the seat / on the stop.
    contact_radii_m : list of dict
        Per segment: ``{(i, j): mid radii of the elements in contact}``.
    events_Pa : ndarray
        Every change of the active set, including those while the stack
        rests on the seat (merged out of ``dp_Pa``: the lift is 0 there).
    """

    dp_Pa: np.ndarray
    lift_m: np.ndarray
    breakpoints_Pa: np.ndarray
    contact_sets: list
    seat_closed: np.ndarray
    on_stop: np.ndarray
    contact_radii_m: list
    events_Pa: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def lift(self, dp):
        """Lift at ``dp`` (Pa) by ``np.interp``; 0 for ``dp <= 0``.

        Above the last table point the last segment is extended linearly
        (exact until the next event, which the table does not know).
        """
        dp = np.asarray(dp, float)
        y = np.interp(dp, self.dp_Pa, self.lift_m)
        hi = dp > self.dp_Pa[-1]
        if np.any(hi):
            slope = (self.lift_m[-1] - self.lift_m[-2]) / (self.dp_Pa[-1] - self.dp_Pa[-2])
            y = np.where(hi, self.lift_m[-1] + slope * (dp - self.dp_Pa[-1]), y)
        return np.where(dp <= 0, 0.0, y)


def _rate_active_set(G, q1, lam, s, tol_l, tol_s, scale_rate):
    """Active set for the next segment from the rate problem at a state.

    Strongly active ``P`` (``lam > 0``) stay active; for the degenerate set
    ``Z`` (``lam = s = 0``) solve the rate LCP with the Schur complement
    ``S = G_ZZ - G_ZP G_PP^-1 G_PZ``, ``r = q1_Z - G_ZP G_PP^-1 q1_P``:
    ``S x - r >= 0, x >= 0``; those with ``x > 0`` become active.
    """
    P = lam > tol_l
    Z = (~P) & (s <= tol_s)
    if not Z.any():
        return P
    iz = np.flatnonzero(Z)
    ip = np.flatnonzero(P)
    GZZ = G[np.ix_(iz, iz)]
    r = q1[iz]
    if ip.size:
        GPP = G[np.ix_(ip, ip)]
        GPZ = G[np.ix_(ip, iz)]
        X = np.linalg.solve(GPP, np.column_stack([GPZ, q1[ip]]))
        S = GZZ - GPZ.T @ X[:, :-1]
        r = r - GPZ.T @ X[:, -1]
    else:
        S = GZZ
    S = 0.5 * (S + S.T)
    x = _lcp(S, r)
    A = P.copy()
    A[iz[x * scale_rate > tol_l]] = True
    return A


def _pivot_tolerances(M: PlateModel, dp_max: float):
    """Zero tolerances of the pivoting tracers: the force scale ``f_ref`` (the port load at
    ``dp_max`` plus the spring preload, :func:`_force_scale`), ``1e-10 f_ref`` for the
    contact forces, and per constraint the gap that this force opens, ``1e-10 f_ref G_kk``.
    Returns ``(f_ref, tol_l, tol_s)``."""
    f_ref = _force_scale(M.stack, dp_max)
    return f_ref, 1e-10 * f_ref, 1e-10 * f_ref * np.diag(M.G)


def _trace_reference(M: PlateModel, dp_max: float):
    """The first tracer: re-solves ``G_AA`` at every event (slow, kept as a test reference)."""
    G, q0, q1 = M.G, M.q0, M.q1
    m = len(q0)
    _, tol_l, tol_s = _pivot_tolerances(M, dp_max)
    delta = M.stack.seat_preload_m
    stop = M.stack.max_lift_m

    lam = _lcp(G, q0)
    s = G @ lam - q0
    dp = 0.0
    A = _rate_active_set(G, q1, lam, s, tol_l, tol_s, dp_max)

    def lift_at(dp_, lam_):
        return M.u0[M.seat_dof] + dp_ * M.u1[M.seat_dof] - M.hseat @ lam_ - delta

    def solve_set(A, dp):
        """Forces and their rates for active set ``A`` at ``dp``, and the gaps."""
        ia = np.flatnonzero(A)
        lam = np.zeros(m)
        dlam = np.zeros(m)
        if ia.size:
            sol = np.linalg.solve(G[np.ix_(ia, ia)], np.column_stack([q0[ia] + dp * q1[ia], q1[ia]]))
            lam[ia] = sol[:, 0]
            dlam[ia] = sol[:, 1]
        s = G @ lam - (q0 + dp * q1)
        ds = G @ dlam - q1
        s[A] = 0.0
        ds[A] = 0.0
        return lam, dlam, s, ds

    dps = [0.0]
    ys = [lift_at(0.0, lam)]
    sets = []
    state = solve_set(A, dp)
    n_zero = 0
    for _ in range(20 * m + 50):
        lam, dlam, s, ds = state
        t = dp_max - dp
        k_ev = -1
        leave = A & (dlam * dp_max < -tol_l)
        if leave.any():
            tl = np.where(leave, np.maximum(lam, 0.0) / np.where(leave, -dlam, 1.0), np.inf)
            k = int(np.argmin(tl))
            if tl[k] < t:
                t, k_ev = float(tl[k]), k
        enter = (~A) & (ds * dp_max < -tol_s)
        if enter.any():
            ts = np.where(enter, np.maximum(s, 0.0) / np.where(enter, -ds, 1.0), np.inf)
            k = int(np.argmin(ts))
            if ts[k] < t:
                t, k_ev = float(ts[k]), k
        lam = lam + t * dlam
        s = s + t * ds
        # anti-cycling: repeated zero-length steps come from round-off in
        # degenerate contacts (zero force and zero gap); coarsen the
        # tolerances by 10 after every 4 such steps in a row
        n_zero = n_zero + 1 if t <= 1e-12 * dp_max else 0
        if n_zero and n_zero % 4 == 0:
            tol_l = tol_l * 10.0
            tol_s = tol_s * 10.0
        if t > 1e-12 * dp_max:
            dp = dp + t
            dps.append(dp)
            ys.append(lift_at(dp, lam))
            sets.append(A.copy())
        if k_ev < 0 or dp >= dp_max * (1 - 1e-14):
            break
        # next active set: try the single pivot of the event index; accept it
        # if the rates are consistent (a leaving force's gap opens, an
        # entering force grows), else solve the rate LCP (degenerate event)
        # after a zero-length step use the rate LCP at once (no cycling)
        ok = t > 1e-12 * dp_max
        if ok:
            A_try = A.copy()
            A_try[k_ev] = not A[k_ev]
            st = solve_set(A_try, dp)
            lam_t, dlam_t, s_t, ds_t = st
        ok = ok and (
            np.all(lam_t[A_try] >= -tol_l)
            and np.all(s_t[~A_try] >= -tol_s[~A_try])
            and (dlam_t[k_ev] * dp_max > tol_l if A_try[k_ev] else ds_t[k_ev] * dp_max >= -tol_s[k_ev])
        )
        if ok:
            A, state = A_try, st
        else:
            A = _rate_active_set(G, q1, lam, s, tol_l, tol_s, dp_max)
            state = solve_set(A, dp)
        if A[M.kind == 2].any():
            # on the stop: the lift stays at max_lift for all larger dp, so
            # the table ends with one flat segment (contact changes behind
            # the stop do not move the seat radius)
            dps.append(dp_max)
            ys.append(stop)
            sets.append(A.copy())
            dp = dp_max
            break
    else:  # pragma: no cover - guard
        raise RuntimeError("shim stack: active-set tracing did not terminate")

    dps = np.array(dps)
    dps[-1] = dp_max
    ys = np.array(ys)
    seat_closed = np.array([bool(a[M.kind == 1].any()) for a in sets])
    on_stop = np.array([bool(a[M.kind == 2].any()) for a in sets])
    # snap exactly: on the seat the lift is 0, on the stop it is max_lift
    for k in range(len(sets)):
        if seat_closed[k]:
            ys[k] = ys[k + 1] = 0.0
        if on_stop[k]:
            ys[k] = ys[k + 1] = stop
    ys = np.maximum(ys, 0.0)
    events = dps[1:-1].copy()
    # merge consecutive segments on the seat: contact changes there do not
    # move the lift (it is 0), so they are not breakpoints of y(dp)
    keep = [0]
    for k in range(1, len(sets)):
        if seat_closed[k] and seat_closed[k - 1]:
            continue
        keep.append(k)
    dps = np.append(dps[keep], dps[-1])
    ys = np.append(ys[keep], ys[-1])
    merged = [sets[k2 - 1] for k2 in keep[1:]] + [sets[-1]]
    sets = merged
    seat_closed = seat_closed[keep]
    on_stop = on_stop[keep]
    contact_sets, radii = [], []
    for a in sets:
        sel = a & (M.kind == 0)
        d = {}
        for (i, j), node in zip(M.pair[sel], M.cnode[sel]):
            d.setdefault((int(i), int(j)), []).append(float(0.5 * (M.nodes[node] + M.nodes[node + 1])))
        contact_sets.append(tuple(sorted(d)))
        radii.append({k: tuple(v) for k, v in sorted(d.items())})
    return LiftTable(dps, ys, dps[1:-1].copy(), contact_sets, seat_closed, on_stop, radii, events)


# -- fast tracer: principal pivoting on a tableau ----------------------------
#
# With active set A (lam_A and s_I basic, s_A = lam_I = 0) the system
# s = G lam - q(dp) is written in the basis of the basic variables b:
#
#     b = T[:, :m] @ n + T[:, m],      d b / d dp = T[:, m + 1],
#
# n the nonbasic variables (s_A, lam_I), which are zero at the solution, so
# T[:, m] holds the values (lam_k for k in A, s_k otherwise) at the current
# dp and T[:, m + 1] their rates.  Row m is the lift at the seat radius,
# y = y_c(dp) - hseat . lam, carried along as one more basic row.  T is the
# principal pivot transform of the tableau [G | -q | -q1] on A:
#
#     T_AA = G_AA^-1,  T_AI = -G_AA^-1 G_AI,  T_IA = G_IA G_AA^-1,
#     T_II = G_II - G_IA G_AA^-1 G_AI       (likewise the value columns).
#
# An event (a basic variable reaching 0) is one diagonal pivot: a rank-one
# update of T, O(m^2), instead of a fresh solve with G_AA and two products
# with G.  Every diagonal pivot exists: the principal pivot transforms of
# the SPD G are P-matrices (positive diagonals); the seat and stop rows
# (+- the same DOF, so G is only semi-definite) are never active together.
# Column m + 2 is the direction of the homotopy that finds the state at
# dp = 0 by the same pivoting (see _trace).
#
# The rank-one update is BLAS dger on column blocks of the Fortran-ordered
# T, each small enough that OpenBLAS runs it on one thread: on a busy
# machine a threaded BLAS call on matrices this small can cost milliseconds,
# so the tracer makes none (no LAPACK factorisation of an m x m matrix).

_BLAS_SERIAL = 6144
"""Elements per BLAS level-2 call: OpenBLAS runs ``dger`` threaded from about
8192 elements (measured here; ``interface/ger.c``), 3/4 of that is safe."""


class _Tableau:
    """The pivoting tableau ``T`` (Fortran order) and its active set ``A``."""

    def __init__(self, M: PlateModel, dp, q_start=None):
        from scipy.linalg.blas import dger  # imported where used (a cached lift table needs no scipy)

        self.dger = dger
        m = len(M.q0)
        self.m = m
        T = np.empty((m + 1, m + 3), order="F")
        q = M.q0 + dp * M.q1
        T[:m, :m] = M.G
        T[:m, m] = -(q if q_start is None else q_start)
        T[:m, m + 1] = -M.q1
        T[:m, m + 2] = 0.0 if q_start is None else -(q - q_start)
        sd = M.seat_dof
        T[m, :m] = -M.hseat
        T[m, m] = M.u0[sd] + dp * M.u1[sd] - M.stack.seat_preload_m
        T[m, m + 1] = M.u1[sd]
        T[m, m + 2] = 0.0
        self.T = T
        self.A = np.zeros(m, bool)
        nb = -(-(m + 1) * (m + 3) // _BLAS_SERIAL)
        w = -(-(m + 3) // nb)
        self.blocks = [(a, min(a + w, m + 3), T[:, a : min(a + w, m + 3)]) for a in range(0, m + 3, w)]

    def pivot(self, k):
        """Principal pivot on ``(k, k)``: exchange ``lam_k`` and ``s_k``.

        ``T'_kk = 1/p, T'_kj = -T_kj/p, T'_ik = T_ik/p,
        T'_ij = T_ij - T_ik T_kj/p`` with ``p = T_kk``.
        """
        T = self.T
        p = T[k, k]
        col = T[:, k].copy()
        row = T[k] / p
        dger = self.dger
        for a, b, blk in self.blocks:
            dger(-1.0, col, row[a:b], a=blk, overwrite_a=1)
        col /= p
        T[:, k] = col
        T[k] = -row
        T[k, k] = 1.0 / p
        self.A[k] = not self.A[k]

    def pivot_set(self, B):
        """Pivot on every index in ``B``: a block principal pivot done one
        index at a time, the largest remaining diagonal first."""
        B = [int(k) for k in B]
        T = self.T
        while B:
            j = max(range(len(B)), key=lambda i: T[B[i], B[i]])
            self.pivot(B.pop(j))

    def fix_feasibility(self, tol_l, tol_s, max_iter):
        """Make the basic solution feasible at the current ``dp`` (after
        round-off in a degenerate homotopy step).

        Block principal pivoting (Judice and Pires 1994): pivot on every
        basic variable below its tolerance at once while their number falls;
        after 3 steps without progress, Murty's single pivot on the last one.
        """
        vals = self.T[: self.m, self.m]
        best, spare = self.m + 1, 3
        for _ in range(max_iter):
            bad = np.flatnonzero(vals < -np.where(self.A, tol_l, tol_s))
            if not bad.size:
                return True
            if bad.size < best:
                best, spare = bad.size, 3
                self.pivot_set(bad)
            elif spare > 0:
                spare -= 1
                self.pivot_set(bad)
            else:
                self.pivot(int(bad[-1]))
        return False

    def drift(self, M: PlateModel, dp):
        """Largest error of the basic values and rates against ``G`` itself,
        per constraint in units of ``G_kk`` (a gap per unit force)."""
        m, T, A = self.m, self.T, self.A
        lam = np.where(A, T[:m, m], 0.0)
        dlam = np.where(A, T[:m, m + 1], 0.0)
        s = M.G @ lam - (M.q0 + dp * M.q1)
        ds = M.G @ dlam - M.q1
        e = np.where(A, s, s - T[:m, m])
        de = np.where(A, ds, ds - T[:m, m + 1])
        d = np.diag(M.G)
        return float(np.max(np.abs(e) / d)), float(np.max(np.abs(de) / d))


def _block_pivot(W, B):
    """Principal block pivot of a small dense tableau ``W`` on ``B``, in place."""
    B = np.asarray(B, dtype=np.intp)
    if B.size == 0:
        return
    Hb = np.linalg.inv(W[np.ix_(B, B)])
    X = Hb @ W[B]  # X[:, B] = I
    colsB = W[:, B].copy()
    W -= colsB @ X
    W[:, B] = colsB @ Hb
    W[B] = -X
    W[np.ix_(B, B)] = Hb


def _rate_set_tableau(tab: _Tableau, tol_l, tol_s, scale_rate, rate_col=None):
    """:func:`_rate_active_set` from the tableau (no solve with ``G_PP``).

    Strongly active ``P`` (``lam > tol_l``) stay active.  For the degenerate
    set ``Z`` the rate LCP needs ``S = G_ZZ - G_ZP G_PP^-1 G_PZ`` and
    ``r = q1_Z - G_ZP G_PP^-1 q1_P``: the tableau of ``P`` restricted to
    ``Z``, which is the small block ``T_ZZ`` (with the rate column) after
    pivoting back the indices of ``Z`` that are in ``A``.
    """
    T, A, m = tab.T, tab.A, tab.m
    rc = m + 1 if rate_col is None else rate_col
    v = T[:m, m]
    lam = np.where(A, v, 0.0)
    s = np.where(A, 0.0, v)
    P = lam > tol_l
    Z = (~P) & (s <= tol_s)
    if not Z.any():
        return P
    iz = np.flatnonzero(Z)
    W = np.empty((iz.size, iz.size + 1))
    W[:, :-1] = T[np.ix_(iz, iz)]
    W[:, -1] = T[iz, rc]
    _block_pivot(W, np.flatnonzero(A[iz]))
    S = W[:, :-1]
    S = 0.5 * (S + S.T)
    x = _lcp(S, -W[:, -1])
    A_new = P.copy()
    A_new[iz[x * scale_rate > tol_l]] = True
    return A_new


_DRIFT_EVERY = 64
"""Events between checks of the tableau against ``G`` (rebuilt if it drifted)."""


def _follow(tab: _Tableau, rc, t_end, tol_l, tol_s, scale, on_event, max_iter):
    """Follow the parameter of column ``rc`` from 0 to ``t_end`` by pivoting.

    Between events the basic values move along column ``rc``; at an event
    the index whose value reaches 0 first is pivoted, unless the step had
    zero length or the new state is inconsistent (a degenerate event), when
    the next active set comes from the rate LCP.  The rules and tolerances
    are those of :func:`_trace_reference`.  ``on_event(t, k_ev)`` is called
    after every step of non-zero length (``k_ev = -1`` at the end) and may
    return True to stop.  Returns the final tolerances.
    """
    T, A, m = tab.T, tab.A, tab.m
    vals, rates = T[:m, m], T[:m, rc]  # views into T
    eps_t = 1e-12 * scale
    ntolv = -np.where(A, tol_l, tol_s)  # -(tolerance of each basic value)
    nrate = ntolv / scale  # rate below which it is an event
    pos = 0.0
    n_zero = 0
    nonzero, argmin, maximum = np.nonzero, np.argmin, np.maximum
    for _ in range(max_iter):
        t = t_end - pos
        k_ev = -1
        idx = nonzero(rates < nrate)[0]
        if idx.size:
            r = maximum(vals[idx], 0.0) / -rates[idx]
            j = int(argmin(r))
            if r[j] < t:
                t, k_ev = float(r[j]), int(idx[j])
        T[:, m] += t * T[:, rc]
        n_zero = n_zero + 1 if t <= eps_t else 0
        if n_zero and n_zero % 4 == 0:
            # anti-cycling, as in _trace_reference
            tol_l = tol_l * 10.0
            tol_s = tol_s * 10.0
            ntolv = -np.where(A, tol_l, tol_s)
            nrate = ntolv / scale
        if t > eps_t:
            pos = pos + t
            if k_ev < 0 or pos >= t_end * (1 - 1e-14):
                on_event(pos, -1)
                return tol_l, tol_s
            if on_event(pos, k_ev):
                return tol_l, tol_s
        elif k_ev < 0:
            on_event(pos, -1)
            return tol_l, tol_s
        ok = t > eps_t
        if ok:
            # single pivot of the event index; keep it if the state stays
            # feasible and the new basic variable grows
            T[k_ev, m] = 0.0
            tab.pivot(k_ev)
            a = A[k_ev]
            tk = tol_l if a else tol_s[k_ev]
            ntolv[k_ev] = -tk
            nrate[k_ev] = -tk / scale
            rk = T[k_ev, rc] * scale
            ok = (rk > tol_l if a else rk >= -tk) and bool((vals >= ntolv).all())
        if not ok:
            A_new = _rate_set_tableau(tab, tol_l, tol_s, scale, rc)
            tab.pivot_set(np.flatnonzero(A_new != A))
            ntolv = -np.where(A, tol_l, tol_s)
            nrate = ntolv / scale
        if on_event(pos, None):
            return tol_l, tol_s
    raise RuntimeError("shim stack: active-set tracing did not terminate")


def _trace(M: PlateModel, dp_max: float, _check=None):
    """Active-set tracing of ``y(dp)`` from 0 to ``dp_max`` by tableau pivoting.

    The same events, tolerances and degenerate-event rule as
    :func:`_trace_reference`; only the linear algebra differs (see the
    comment above :class:`_Tableau`).  The state at ``dp = 0`` comes from a
    homotopy ``q(tau) = q_s + tau (q0 - q_s)``, ``q_s = -|q0|``, whose
    solution at ``tau = 0`` is ``lam = 0``, followed to ``tau = 1`` by the
    same pivoting.  ``_check(tab, dp)`` is called after every event (tests).
    """
    q0 = M.q0
    m = len(q0)
    st = M.stack
    f_ref, tol_l, tol_s = _pivot_tolerances(M, dp_max)
    stop_idx = np.flatnonzero(M.kind == 2)
    max_iter = 20 * m + 50

    # the state at dp = 0
    tab = _Tableau(M, 0.0, q_start=-np.abs(q0))
    T, A = tab.T, tab.A
    _follow(tab, m + 2, 1.0, tol_l, tol_s, 1.0, lambda t, k: False, max_iter)
    T[:m, m + 2] = 0.0
    if not tab.fix_feasibility(tol_l, tol_s, 50 * m + 50):  # pragma: no cover - guard
        raise RuntimeError("shim stack: the LCP at dp = 0 did not converge")
    dps = [0.0]
    ys = [float(T[m, m])]
    sets = []
    tab.pivot_set(np.flatnonzero(_rate_set_tableau(tab, tol_l, tol_s, dp_max) != A))
    tol_drift = 1e-2 * 1e-10 * f_ref
    n_ev = [0]

    def on_event(dp, k_ev):
        if k_ev is not None:  # a step of non-zero length
            dps.append(dp)
            ys.append(T[m, m])
            sets.append(A.copy())
            if k_ev < 0:
                return True
            return False
        # after the pivot(s) of an event
        n_ev[0] += 1
        if _check is not None:
            _check(tab, dp)
        if n_ev[0] % _DRIFT_EVERY == 0:
            e, de = tab.drift(M, dp)
            if max(e, de * dp_max) > tol_drift:
                _rebuild(tab, M, dp)
        if stop_idx.size and A[stop_idx].any():
            # on the stop: the lift stays at max_lift for all larger dp
            dps.append(dp_max)
            ys.append(st.max_lift_m)
            sets.append(A.copy())
            return True
        return False

    _follow(tab, m + 1, dp_max, tol_l, tol_s, dp_max, on_event, max_iter)
    return _finish_table(M, np.array(dps), np.array(ys, dtype=float), np.array(sets), dp_max)


def _rebuild(tab: _Tableau, M: PlateModel, dp):
    """Rebuild the tableau of the current active set from ``G`` at ``dp``."""
    fresh = _Tableau(M, dp)
    fresh.pivot_set(np.flatnonzero(tab.A))
    tab.T[:] = fresh.T


def _finish_table(M: PlateModel, dps, ys, S, dp_max):
    """Build the :class:`LiftTable` from the traced segments (vectorised).

    ``S[k]`` is the active set on ``[dps[k], dps[k+1]]``.  The same rules as
    the end of :func:`_trace_reference`: snap the lift to 0 on the seat and to
    ``max_lift`` on the stop, merge consecutive segments on the seat.
    """
    stop = M.stack.max_lift_m
    dps = dps.copy()
    dps[-1] = dp_max
    ys = ys.astype(float).copy()
    seat_closed = S[:, M.kind == 1].any(axis=1)
    on_stop = S[:, M.kind == 2].any(axis=1)
    k = np.flatnonzero(seat_closed)
    ys[k] = 0.0
    ys[k + 1] = 0.0
    k = np.flatnonzero(on_stop)
    ys[k] = stop
    ys[k + 1] = stop
    ys = np.maximum(ys, 0.0)
    events = dps[1:-1].copy()
    nseg = len(S)
    kept = np.ones(nseg, bool)
    kept[1:] = ~(seat_closed[1:] & seat_closed[:-1])
    keep = np.flatnonzero(kept)
    src = np.append(keep[1:] - 1, nseg - 1)  # the last set of each merged run
    dps = np.append(dps[keep], dps[-1])
    ys = np.append(ys[keep], ys[-1])
    S = S[src]
    seat_closed = seat_closed[keep]
    on_stop = on_stop[keep]

    # contact pairs and radii per segment, updated by the changes only
    ci = np.flatnonzero(M.kind == 0)
    pairs = [(int(i), int(j)) for i, j in M.pair[ci]]
    mid = (0.5 * (M.nodes[M.cnode[ci]] + M.nodes[M.cnode[ci] + 1])).tolist()
    pos = {}  # contact column -> its rank in its pair
    members = {}
    for c, pr in enumerate(pairs):
        lst = members.setdefault(pr, [])
        pos[c] = len(lst)
        lst.append(c)
    Sc = S[:, ci]
    on = {pr: [False] * len(lst) for pr, lst in members.items()}

    def radii_of(pr):
        return tuple(mid[c] for c, f in zip(members[pr], on[pr]) if f)

    contact_sets, radii = [], []
    d = {}
    keys = ()
    rows, cols = np.nonzero(np.vstack([Sc[:1], Sc[1:] ^ Sc[:-1]]) if len(Sc) else Sc)
    rows, cols = rows.tolist(), cols.tolist()
    p = 0
    for seg in range(len(Sc)):
        touched = set()
        while p < len(rows) and rows[p] == seg:
            c = cols[p]
            pr = pairs[c]
            on[pr][pos[c]] = not on[pr][pos[c]]
            touched.add(pr)
            p += 1
        if touched:
            d = dict(d)
            for pr in touched:
                tup = radii_of(pr)
                if tup:
                    d[pr] = tup
                else:
                    d.pop(pr, None)
            keys = tuple(sorted(d))
            d = {k2: d[k2] for k2 in keys}
        contact_sets.append(keys)
        radii.append(dict(d))
    return LiftTable(dps, ys, dps[1:-1].copy(), contact_sets, seat_closed, on_stop, radii, events)


def lift_table(stack: Stack, dp_max_Pa: float = 200e5, n_elements: int = DEFAULT_ELEMENTS) -> LiftTable:
    """Exact piecewise-linear lift table ``y(dp)`` at the seat radius.

    Parameters
    ----------
    stack : Stack
    dp_max_Pa : float
        Last pressure drop of the table, Pa.
    n_elements : int
        Elements between the clamp and the largest OD (nodes are added at
        every OD, the seat, port and spring radii).

    Returns
    -------
    LiftTable

    Notes
    -----
    With the active set ``A`` fixed, the contact forces
    ``lam_A = G_AA^-1 (q0_A + dp q1_A)`` and the lift are affine in ``dp``;
    the segment ends at the smallest ``dp`` where an active force reaches 0 or
    an inactive gap closes.  Degenerate events are resolved by the rate LCP.
    Each event is one principal pivot of a tableau that holds ``G_AA^-1``
    and the Schur complement of the active set (a rank-one update), not a
    fresh solve; see :func:`_trace`.
    """
    if not (dp_max_Pa > 0):
        raise ValueError("dp_max_Pa must be > 0")
    M = plate_model(stack, n_elements)
    try:
        return _trace(M, float(dp_max_Pa))
    except (RuntimeError, np.linalg.LinAlgError):  # pragma: no cover - guard
        # the pivoting did not converge: the first tracer (slow, same table)
        return _trace_reference(M, float(dp_max_Pa))
