# SPDX-License-Identifier: Apache-2.0
"""Fit the TTX25 unit's viscosity-temperature slope to the one dyno run that warms.

``t1_3_3_18_18_s5_n100_50psi`` (HS 3/3, LS 18/18, 50 psi, 100 cycles at 5 in/s) warms by
about 2.4 K on the body sensor while its peaks fade.  This script reads the run from
../shared/data/dyno/ohlins_ttx25/runs at run time (never copied into the repository; it exits
with a message when the run is absent) and measures, for the data and for the model driven by
the run's displacement and temperature column (``thermal.mode = "measured"``), the slope of
each cycle's extreme against that cycle's mean temperature (N/K), by least squares over all
cycles:

    F_ext,c = a + s (T_c - mean T),  SE(s) = sqrt(sum r_c^2 / (n - 2) / sum (T_c - mean T)^2).

The oil's viscosity at the fit's temperature (``oil.blend_pressures_at_degC``, 25 degC) is
held, so the forces of the fit barely move: for a trial ``nu_100`` (the viscosity at
100 degC), ``nu_40`` is the root of ``nu(T_fit; nu_40, nu_100) = nu(T_fit)`` of the file, by
the core's Walther law (:meth:`damperlab.Damper.oil_properties`).  ``nu_100`` is then the
minimiser of

    J = sum_{d in reb, comp} (s_model,d - s_data,d)^2 / SE_d^2,

with ``SE_d`` the standard error of the slope of the model-minus-data extremes (it holds the
drive's cycle-to-cycle noise that model and data do not share).

Prints both slopes at the file's oil and at the fitted one, the viscosity ratio from 25 to
75 degC that each implies, and the interval of ``nu_100`` where ``J`` stays within 3.84 of its
minimum (95 % for one parameter).  ``--write`` writes the two viscosity points (and nothing else)
into ``dampers/ttx25.toml``.

    python benchmarks/bench_ttx_warm.py [--write]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize_scalar
from scipy.stats import linregress

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_ttx_dyno import write_back  # noqa: E402
from bench_validate import campaign_text  # noqa: E402

from _paths import ttx_runs  # noqa: E402
from damperlab import compare as cmp  # noqa: E402
from damperlab.fvc import read_campaign  # noqa: E402
from damperlab.io.measured import per_cycle, read_measurement  # noqa: E402
from damperlab.model import Damper  # noqa: E402

UNIT = ROOT / "dampers" / "ttx25.toml"
RUN = "t1_3_3_18_18_s5_n100_50psi"
NU40, NU100 = "oil.viscosity_40degC_cSt", "oil.viscosity_100degC_cSt"


def cycle_extremes(F, bounds):
    """Each whole cycle's maximum and minimum force (N), shape ``(n_cycles, 2)``."""
    return np.column_stack([per_cycle(F, bounds, np.max), per_cycle(F, bounds, np.min)])


def temperature_slope(y, Tc):
    """Least-squares slope of ``y`` against ``Tc`` and its standard error (module docstring;
    ``scipy.stats.linregress``)."""
    f = linregress(Tc, y)
    return float(f.slope), float(f.stderr)


def nu40_holding(damper: Damper, nu100: float, T_keep_degC: float) -> float:
    """``nu_40`` (cSt) that keeps the damper's viscosity at ``T_keep_degC`` with ``nu_100``."""
    target = damper.oil_properties(T_keep_degC)["viscosity_cSt"]

    def miss(nu40):
        return damper.with_overrides({NU40: nu40, NU100: nu100}).oil_properties(T_keep_degC)["viscosity_cSt"] - target

    return float(brentq(miss, nu100 * 1.0001, 200.0, xtol=1e-6))


class WarmRun:
    """The warming run, its cycles and the data's slopes."""

    def __init__(self, path: Path, settings: dict):
        self.meas = read_measurement(path)
        self.settings = settings
        self.bounds = cmp.measured_cycles(self.meas)
        T = self.meas.temperature - 273.15
        self.Tc = per_cycle(T, self.bounds, np.mean)
        self.ext_data = cycle_extremes(self.meas.F, self.bounds)
        self.data = [temperature_slope(self.ext_data[:, j], self.Tc) for j in (0, 1)]

    def model(self, damper: Damper) -> dict:
        """The model's slopes, and those of model minus data, for rebound and compression."""
        d, follow, _ = cmp.temperature_drive(damper.with_overrides(self.settings), self.meas)
        F, _ = cmp.drive(d, self.meas, temperature=follow)
        e = cycle_extremes(F, self.bounds)
        return {
            "model": [temperature_slope(e[:, j], self.Tc) for j in (0, 1)],
            "diff": [temperature_slope(e[:, j] - self.ext_data[:, j], self.Tc) for j in (0, 1)],
        }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write the two viscosity points into dampers/ttx25.toml")
    a = ap.parse_args(argv)
    runs = ttx_runs()
    path = next((p for p in runs if p.stem == RUN), None)
    if path is None:
        print(f"TTX25 run {RUN} not found (../shared/data/dyno/ohlins_ttx25/runs): nothing to do")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        c = Path(tmp) / "campaign.toml"
        c.write_text(campaign_text(UNIT, path.parent, True))
        item = next(r for r in read_campaign(c)["runs"] if r["name"] == RUN)
    base = Damper.load(UNIT)
    T_keep = float(base.definition.data["oil"]["blend_pressures_at_degC"])
    run = WarmRun(path, dict(item["set"]))
    t0 = time.perf_counter()
    print(f"{RUN}: {len(run.Tc)} cycles, body {run.Tc.min():.2f} to {run.Tc.max():.2f} degC")
    print("slope of the cycles' extremes against temperature (N/K), rebound / compression:")
    (sr, er), (sc, ec) = run.data
    print(f"  data                              {sr:+.3f} +- {er:.3f} / {sc:+.3f} +- {ec:.3f}")

    def at(nu100):
        nu40 = nu40_holding(base, nu100, T_keep)
        d = base.with_overrides({NU40: nu40, NU100: nu100})
        return nu40, d, run.model(d)

    def cost(log_nu100):
        _, _, m = at(float(np.exp(log_nu100)))
        return sum(((m["model"][j][0] - run.data[j][0]) / m["diff"][j][1]) ** 2 for j in (0, 1))

    def show(label, nu40, nu100, d, m):
        r = d.oil_properties(75.0)["viscosity_cSt"] / d.oil_properties(T_keep)["viscosity_cSt"]
        (mr, _), (mc, _) = m["model"]
        (dr, der), (dc, dec) = m["diff"]
        print(
            f"  {label:12s} nu40 {nu40:6.3f} nu100 {nu100:6.3f} cSt  {mr:+.3f} / {mc:+.3f}"
            f"   model - data {dr:+.3f} +- {der:.3f} / {dc:+.3f} +- {dec:.3f}   nu(75)/nu({T_keep:g}) {r:.3f}"
        )

    oil = base.definition.data["oil"]
    show("file", oil["viscosity_40degC_cSt"], oil["viscosity_100degC_cSt"], base, run.model(base))
    lo, hi = np.log(2.0), np.log(20.0)
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 0.01})
    nu100 = float(np.exp(res.x))
    nu40, d, m = at(nu100)
    show("fitted", nu40, nu100, d, m)

    def edge(x):
        return cost(x) - res.fun - 3.84

    band = []
    for end in (lo, hi):
        band.append(float(np.exp(brentq(edge, res.x, end, xtol=0.01))) if edge(end) > 0 else float("nan"))
    print(
        f"  J = {res.fun:.3f}; nu100 95 % interval (J_min + 3.84) {min(band):.2f} to {max(band):.2f} cSt;"
        f" {time.perf_counter() - t0:.0f} s"
    )
    if a.write:
        write_back({NU40: nu40, NU100: nu100})
        print(f"wrote {NU40} and {NU100} into {UNIT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
