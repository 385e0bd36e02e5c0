# SPDX-License-Identifier: Apache-2.0
"""The vehicle of the rig: a quarter car or a 7-DOF four-post car, read from TOML.

:class:`Vehicle` holds the masses, inertias, springs, anti-roll bars, tyres and
motion ratios (units in the key names of the file) and builds the linear state
space of the ride model described in :mod:`damperlab.vehicle.rig`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DamperlabError, DefinitionError

__all__ = ["G", "CORNERS", "RigError", "Corner", "Vehicle"]


G = 9.80665
CORNERS = ("FL", "FR", "RL", "RR")


class RigError(DamperlabError, RuntimeError):
    """A run that cannot go on: a damper beyond its stroke, a failed FMU, a bad option."""


_AXLE_KEYS = {  # key -> (required, must be > 0, or >= 0)
    "track_m": (True, ">0"),
    "unsprung_mass_kg": (True, ">0"),
    "spring_rate_N_mm": (True, ">0"),
    "spring_motion_ratio": (True, ">0"),
    "damper_motion_ratio": (True, ">0"),
    "anti_roll_bar_N_mm": (False, ">=0"),
    "tyre_stiffness_N_mm": (True, ">0"),
    "tyre_damping_N_s_m": (False, ">=0"),
    "damper_static_extension_mm": (False, "any"),
    "top_mount_stiffness_N_mm": (False, ">0"),
    "top_mount_damping_N_s_m": (False, ">0"),
}


_BODY_KEYS = {
    "sprung_mass_kg": ">0",
    "pitch_inertia_kg_m2": ">0",
    "roll_inertia_kg_m2": ">0",
    "wheelbase_m": ">0",
    "cg_to_front_axle_m": ">0",
}


def _check(file, key, value, rule):
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise DefinitionError(file, key, value, "must be a finite number")
    if rule == ">0" and not value > 0:
        raise DefinitionError(
            file,
            key,
            value,
            "must be positive"
            + (" (a motion ratio of 0 would disconnect the part from the wheel)" if "ratio" in key else ""),
        )
    if rule == ">=0" and value < 0:
        raise DefinitionError(file, key, value, "must not be negative")
    return float(value)


@dataclass
class Corner:
    """One suspension corner, at the wheel, in SI units."""

    name: str
    x_m: float
    y_m: float
    unsprung_mass_kg: float
    wheel_rate_N_m: float  # spring rate times spring motion ratio squared
    damper_motion_ratio: float  # damper travel / wheel travel
    arb_N_m: float  # anti-roll bar wheel rate of the axle
    tyre_stiffness_N_m: float
    tyre_damping_N_s_m: float
    damper_static_extension_m: float = 0.0
    top_mount_stiffness_N_m: float | None = None
    top_mount_damping_N_s_m: float | None = None
    static_body_load_N: float = 0.0

    @property
    def has_top_mount(self) -> bool:
        return self.top_mount_stiffness_N_m is not None


@dataclass
class Vehicle:
    """A ride model: the 7-DOF full vehicle or a quarter car (``kind``).

    Load one with :meth:`load` (TOML with units in the key names, see
    ``vehicles/passenger_car.toml``) and take a corner of it with :meth:`quarter`.
    """

    name: str
    kind: str  # "full" or "quarter"
    sprung_mass_kg: float
    pitch_inertia_kg_m2: float
    roll_inertia_kg_m2: float
    wheelbase_m: float
    cg_to_front_axle_m: float
    corners: list
    file: str = "<dict>"
    source: str = ""

    @property
    def track_m(self) -> float:
        return float(np.mean([2 * abs(c.y_m) for c in self.corners])) if self.kind == "full" else 1.55

    @classmethod
    def load(cls, path, overrides=None) -> Vehicle:
        """Read and validate a vehicle definition TOML, or a built-in vehicle by name.

        Parameters
        ----------
        path : str or Path
            A TOML file, or a built-in name (``passenger_car``).
        overrides : list of str or dict, optional
            ``KEY=VALUE`` overrides by dotted key, e.g. ``body.mass_kg=1500``.

        Raises
        ------
        DefinitionError
            A missing or impossible value (negative mass, motion ratio 0, ...), naming
            the file and the key.
        """
        from ..definition import parse_overrides, resolve_path, set_dotted

        path = resolve_path(path, "vehicles")
        try:
            data = tomllib.loads(path.read_text())
        except OSError as exc:
            raise DefinitionError(str(path), "", None, f"cannot read: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise DefinitionError(str(path), "", None, f"not valid TOML: {exc}") from None
        for k, v in parse_overrides(overrides, str(path)):
            set_dotted(data, k, v, str(path))
        return cls.from_dict(data, str(path))

    @classmethod
    def from_dict(cls, data: dict, file="<dict>") -> Vehicle:
        body = data.get("body", {})
        b = {}
        for k, rule in _BODY_KEYS.items():
            if k not in body:
                raise DefinitionError(file, f"body.{k}", None, "missing")
            b[k] = _check(file, f"body.{k}", body[k], rule)
        L, a = b["wheelbase_m"], b["cg_to_front_axle_m"]
        if not a < L:
            raise DefinitionError(file, "body.cg_to_front_axle_m", a, f"must be less than the wheelbase {L} m")
        corners = []
        m = b["sprung_mass_kg"]
        for axle, x, share in (("front", a, (L - a) / L), ("rear", -(L - a), a / L)):
            ax = data.get("axle", {}).get(axle)
            if ax is None:
                raise DefinitionError(file, f"axle.{axle}", None, "missing axle table")
            v = {}
            for k, (req, rule) in _AXLE_KEYS.items():
                if k not in ax:
                    if req:
                        raise DefinitionError(file, f"axle.{axle}.{k}", None, "missing")
                    continue
                v[k] = _check(file, f"axle.{axle}.{k}", ax[k], rule)
            unknown = set(ax) - set(_AXLE_KEYS)
            if unknown:
                raise DefinitionError(
                    file,
                    f"axle.{axle}.{sorted(unknown)[0]}",
                    ax[sorted(unknown)[0]],
                    f"unknown key (known: {', '.join(_AXLE_KEYS)})",
                )
            if ("top_mount_stiffness_N_mm" in v) != ("top_mount_damping_N_s_m" in v):
                raise DefinitionError(
                    file,
                    f"axle.{axle}.top_mount_damping_N_s_m",
                    None,
                    "a top mount needs both top_mount_stiffness_N_mm and "
                    "top_mount_damping_N_s_m (a massless mount without damping has no state)",
                )
            for side, y in (("L", v["track_m"] / 2), ("R", -v["track_m"] / 2)):
                corners.append(
                    Corner(
                        name=("F" if axle == "front" else "R") + side,
                        x_m=x,
                        y_m=y,
                        unsprung_mass_kg=v["unsprung_mass_kg"],
                        wheel_rate_N_m=v["spring_rate_N_mm"] * 1e3 * v["spring_motion_ratio"] ** 2,
                        damper_motion_ratio=v["damper_motion_ratio"],
                        arb_N_m=v.get("anti_roll_bar_N_mm", 0.0) * 1e3,
                        tyre_stiffness_N_m=v["tyre_stiffness_N_mm"] * 1e3,
                        tyre_damping_N_s_m=v.get("tyre_damping_N_s_m", 0.0),
                        damper_static_extension_m=v.get("damper_static_extension_mm", 0.0) * 1e-3,
                        top_mount_stiffness_N_m=(
                            v["top_mount_stiffness_N_mm"] * 1e3 if "top_mount_stiffness_N_mm" in v else None
                        ),
                        top_mount_damping_N_s_m=v.get("top_mount_damping_N_s_m"),
                        static_body_load_N=m * G * share / 2,
                    )
                )
        meta = data.get("vehicle", {})
        return cls(
            meta.get("name", Path(file).stem),
            "full",
            m,
            b["pitch_inertia_kg_m2"],
            b["roll_inertia_kg_m2"],
            L,
            a,
            corners,
            file,
            meta.get("source", ""),
        )

    def quarter(self, corner="RL") -> Vehicle:
        """The quarter car of one corner: its static sprung-mass share and its suspension
        (the anti-roll bar does not act in a quarter car)."""
        c = next((c for c in self.corners if c.name == corner.upper()), None)
        if c is None:
            raise RigError(f"no corner {corner!r} (use {', '.join(CORNERS)})")
        q = Corner(**{**c.__dict__, "x_m": 0.0, "y_m": 0.0, "arb_N_m": 0.0})
        ms = c.static_body_load_N / G
        return Vehicle(
            f"{self.name} quarter {c.name}", "quarter", ms, 1.0, 1.0, self.wheelbase_m, 0.0, [q], self.file, self.source
        )

    @classmethod
    def quarter_car(
        cls,
        sprung_mass_kg,
        unsprung_mass_kg,
        spring_rate_N_m,
        tyre_stiffness_N_m,
        tyre_damping_N_s_m=0.0,
        damper_motion_ratio=1.0,
        top_mount_stiffness_N_m=None,
        top_mount_damping_N_s_m=None,
    ) -> Vehicle:
        """A quarter car from numbers (wheel rate ``spring_rate_N_m`` at the wheel)."""
        for k, val in dict(
            sprung_mass_kg=sprung_mass_kg,
            unsprung_mass_kg=unsprung_mass_kg,
            spring_rate_N_m=spring_rate_N_m,
            tyre_stiffness_N_m=tyre_stiffness_N_m,
            damper_motion_ratio=damper_motion_ratio,
        ).items():
            _check("<quarter_car>", k, val, ">0")
        c = Corner(
            "RL",
            0.0,
            0.0,
            unsprung_mass_kg,
            spring_rate_N_m,
            damper_motion_ratio,
            0.0,
            tyre_stiffness_N_m,
            tyre_damping_N_s_m,
            0.0,
            top_mount_stiffness_N_m,
            top_mount_damping_N_s_m,
            sprung_mass_kg * G,
        )
        return cls("quarter car", "quarter", sprung_mass_kg, 1.0, 1.0, 2.7, 0.0, [c])

    # ------------------------------------------------------------------ matrices
    def matrices(self):
        """Linear model ``M q'' + C q' + K q = B_r r + B_rd r' + B_F F`` plus the top-mount states.

        Returns
        -------
        dict
            ``A`` (n x n), ``B`` (n x 3nc; columns r, r', F), ``T`` (nc x nb), and the
            index layout ``nb``, ``nc``, ``nq``, ``mount`` (corner indices with a mount).
        """
        cs = self.corners
        nc = len(cs)
        if self.kind == "full":
            T = np.array([[1.0, -c.x_m, c.y_m] for c in cs])
            Mb = np.diag([self.sprung_mass_kg, self.pitch_inertia_kg_m2, self.roll_inertia_kg_m2])
        else:
            T = np.ones((nc, 1))
            Mb = np.array([[self.sprung_mass_kg]])
        nb = T.shape[1]
        Ks = np.diag([c.wheel_rate_N_m for c in cs])
        for i, ci in enumerate(cs):
            for j, cj in enumerate(cs):
                if i != j and ci.x_m == cj.x_m and self.kind == "full":
                    Ks[i, i] += ci.arb_N_m
                    Ks[i, j] -= ci.arb_N_m
        kt = np.array([c.tyre_stiffness_N_m for c in cs])
        ct = np.array([c.tyre_damping_N_s_m for c in cs])
        mr = np.array([c.damper_motion_ratio for c in cs])
        mu = np.array([c.unsprung_mass_kg for c in cs])
        nq = nb + nc
        K = np.zeros((nq, nq))
        K[:nb, :nb] = T.T @ Ks @ T
        K[:nb, nb:] = -T.T @ Ks
        K[nb:, :nb] = -Ks @ T
        K[nb:, nb:] = Ks + np.diag(kt)
        C = np.zeros((nq, nq))
        C[nb:, nb:] = np.diag(ct)
        M = np.zeros((nq, nq))
        M[:nb, :nb] = Mb
        M[nb:, nb:] = np.diag(mu)
        Br = np.zeros((nq, nc))
        Br[nb:, :] = np.diag(kt)
        Brd = np.zeros((nq, nc))
        Brd[nb:, :] = np.diag(ct)
        BF = np.zeros((nq, nc))
        BF[:nb, :] = -T.T @ np.diag(mr)
        BF[nb:, :] = np.diag(mr)
        mount = [i for i, c in enumerate(cs) if c.has_top_mount]
        nm = len(mount)
        n = 2 * nq + nm
        Minv = np.linalg.inv(M)
        A = np.zeros((n, n))
        A[:nq, nq : 2 * nq] = np.eye(nq)
        A[nq : 2 * nq, :nq] = -Minv @ K
        A[nq : 2 * nq, nq : 2 * nq] = -Minv @ C
        B = np.zeros((n, 3 * nc))
        B[nq : 2 * nq, :nc] = Minv @ Br
        B[nq : 2 * nq, nc : 2 * nc] = Minv @ Brd
        B[nq : 2 * nq, 2 * nc :] = Minv @ BF
        for k, i in enumerate(mount):
            kb, cb = cs[i].top_mount_stiffness_N_m, cs[i].top_mount_damping_N_s_m
            A[2 * nq + k, 2 * nq + k] = -kb / cb
            B[2 * nq + k, 2 * nc + i] = 1.0 / cb
        return dict(A=A, B=B, M=M, K=K, C=C, T=T, nb=nb, nc=nc, nq=nq, mount=mount, mr=mr, kt=kt, ct=ct, BF=BF, Ks=Ks)

    def modal(self, damper_rate_N_s_m=None):
        """Undamped eigenfrequencies (Hz) of ``M q'' + K q = 0``, ascending (numpy ``eig``)."""
        m = self.matrices()
        w2 = np.linalg.eigvals(np.linalg.solve(m["M"], m["K"]))
        return np.sort(np.sqrt(np.abs(w2.real))) / (2 * np.pi)
