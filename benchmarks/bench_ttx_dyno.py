# SPDX-License-Identifier: Apache-2.0
"""Calibrate the TTX25 dyno unit (``dampers/ttx25.toml``) on the six Öhlins TTX25 dyno runs.

Reads the runs from ../shared/data/dyno/ohlins_ttx25/runs at run time (never copied into
the repository; the script exits with a message when they are absent) and fits, once over
all six runs (a campaign: the gas preload and the four adjuster positions of each run come
from its file name), the values of the unit that the chart cannot give:

- per direction, the adjuster laws of the head valves: the needle area per click
  (``valves.needle_{c,r}.area_per_click_mm2``) and the poppet preload at 0 turns and per
  turn (``valves.poppet_{c,r}.preload_N``, ``preload_per_turn_N``);
- the rod seal friction ``F_c = coulomb_N + coulomb_N_per_bar (p_R - p_atm)``;
- the rod diameter (the runs have three gas preloads: the gas force identifies the rod area);
- the nuisance values of the rig: one force-channel delay and one load-cell zero.

Options add, per direction, the poppet spring rates and their growth per turn
(``--free-springs``) and the width of each poppet's opening (``--free-ramps``), and the seal's
presliding stiffness (``--free-presliding``); ``dampers/ttx25.toml`` holds the fit with all
three.  ``--free-needles`` and ``--free-gas-volume`` are measured alternatives that the file
does not take (docs/calibration.md says why).  Everything else (the needle exponents and
transition pressure, the geometry, the oil) stays as the chart fit and the file give it.
Start point: the chart fit (``dampers/ttx25_catalogue.toml``) for the valve laws and the
round values of :data:`START` for the rest, never the result of an earlier dyno fit, so that
``bench_validate.py --chart-start`` can refit the same values without the held-out run from
the same start.

Prints the fitted values with their 95 % intervals, the per-run RMSE and radial SD, and the
model's change of the compression and rebound peaks between HS settings against the dyno's.
``--write`` writes the fitted values (and nothing else) into ``dampers/ttx25.toml``.

    python benchmarks/bench_ttx_dyno.py [--write] [--max-nfev N] [--max-cycles N] [--settle-cycles N]
        [--free-springs] [--free-presliding] [--free-ramps] [--free-gas-volume] [--free-needles]
        [--hold-friction] [--from-file]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_validate import campaign_text  # noqa: E402

from _paths import ttx_runs  # noqa: E402
from damperlab import calibrate as cal  # noqa: E402
from damperlab.definition import Definition  # noqa: E402

UNIT = ROOT / "dampers" / "ttx25.toml"
CATALOGUE = ROOT / "dampers" / "ttx25_catalogue.toml"

#: The values fitted on the dyno campaign (shared over all runs; the rod is added by the
#: calibration because the runs have several gas preloads).
PARAMS = (
    "valves.needle_c.area_per_click_mm2",
    "valves.needle_r.area_per_click_mm2",
    "valves.poppet_c.preload_N",
    "valves.poppet_c.preload_per_turn_N",
    "valves.poppet_r.preload_N",
    "valves.poppet_r.preload_per_turn_N",
    "friction.coulomb_N",
    "friction.coulomb_N_per_bar",
)

#: With ``--free-springs`` (a second stage, after a fit of :data:`PARAMS` was written): the
#: poppet spring rates and their growth per turn, per direction (the chart fit shares one law
#: between the two poppets), with the seal friction held at the file's value.  Freed
#: together with the friction, the fit lowers the friction (15.9 N + 0.469 N/bar) to buy the
#: LS 24 runs' blow-off plateau, and the model's reversal band falls to 20.5 N against the
#: dyno's 24.8 N at 50 psi: the band measures the friction directly, so the friction stays.
SPRINGS = (
    "valves.poppet_c.spring_rate_N_per_mm",
    "valves.poppet_c.spring_rate_growth_per_turn",
    "valves.poppet_r.spring_rate_N_per_mm",
    "valves.poppet_r.spring_rate_growth_per_turn",
)

#: With ``--free-presliding``: the rod seal's elastic presliding stiffness.  Left out, it stays
#: at the file's value; the earlier files had the generic calibration's 7.6 N/mm (2 to 3 mm of
#: elastic travel before the seal slides), and freed it fits to about 100 N/mm
#: (docs/calibration.md, "The seal's presliding stiffness and the poppets' opening").
PRESLIDING = ("friction.presliding_stiffness_N_per_mm",)

#: With ``--free-ramps``: the width of each poppet's regularised opening (``ramp_bar``, the
#: pressure over which the lift leaves the seat).  The chart fit does not fit it (0.05 bar,
#: representative); its start is a round 0.5 bar.
RAMPS = ("valves.poppet_c.ramp_bar", "valves.poppet_r.ramp_bar")

#: With ``--free-needles``: the shape of each needle's law, its laminar-turbulent transition
#: pressure and the exponent of its area against the open clicks (the chart fit's values are
#: the start; they were never refitted on the dyno runs).
NEEDLES = (
    "valves.needle_c.transition_pressure_bar",
    "valves.needle_r.transition_pressure_bar",
    "valves.needle_c.area_exponent",
    "valves.needle_r.area_exponent",
)

#: With ``--free-gas-volume``: the reservoir's gas volume at rest (representative in the file,
#: 15 cm^3).  Its gas spring, ``p0 A_rod^2 / V_gas`` per unit stroke, grows with the preload, so
#: runs at several preloads see it as a force that changes along the stroke.  Its start is the
#: representative 15 cm^3 (:data:`START`).
GAS = ("gas.volume_cm3",)

#: Start values that do not come from the chart: round numbers, not an earlier fit.
START = {
    "friction.coulomb_N": 20.0,
    "friction.coulomb_N_per_bar": 0.5,
    "friction.presliding_stiffness_N_per_mm": 100.0,
    "valves.poppet_c.ramp_bar": 0.5,
    "valves.poppet_r.ramp_bar": 0.5,
    "geometry.rod_diameter_mm": 10.0,
    "gas.volume_cm3": 15.0,
}


def start_overrides(params=PARAMS) -> dict:
    """The start point: the chart fit's value of every ``valves.*`` key in *params*
    (``dampers/ttx25_catalogue.toml``), then :data:`START` for every fitted key it names
    (the values the chart fit did not fit, such as the poppets' ``ramp_bar``, and the
    friction) and for the rod, which the calibration adds."""
    chart = Definition.load(CATALOGUE)
    out = {k: float(chart.get(k)) for k in params if k.startswith("valves.")}
    out.update({k: v for k, v in START.items() if k in params or k.startswith("geometry.")})
    return out


def peak_changes(cal_obj, runs) -> dict:
    """Model and measured change of the cycle-mean compression / rebound peaks (N) between
    the runs named in :data:`PAIRS`, each on its own scored cycles."""
    import numpy as np

    F = cal_obj.predict(runs)
    by = {r.name: (r, f) for r, f in zip(runs, F)}
    out = {}
    for a, b in PAIRS:
        if a not in by or b not in by:
            continue
        (ra, fa), (rb, fb) = by[a], by[b]
        ka, kb = ra.ok, rb.ok
        d = {
            "comp_model": float(np.min(fb[kb]) - np.min(fa[ka])),
            "comp_data": float(np.min(rb.F[kb]) - np.min(ra.F[ka])),
            "reb_model": float(np.max(fb[kb]) - np.max(fa[ka])),
            "reb_data": float(np.max(rb.F[kb]) - np.max(ra.F[ka])),
        }
        out[f"{a} -> {b}"] = d
    return out


#: HS changes at one LS setting and gas charge (the HS-turn checks of tests/test_ttx.py).
PAIRS = (
    ("t1_1_1_18_18_s5_n10_50psi", "t1_3_3_18_18_s5_n100_50psi"),
    ("t1_2_2_24_24_s5_n10_100psi", "t1_3_3_24_24_s5_n10_100psi"),
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--max-nfev",
        type=int,
        default=5,
        help="least-squares evaluations (default 5; the values in dampers/ttx25.toml: --free-springs "
        "--free-presliding --free-ramps --max-nfev 30)",
    )
    ap.add_argument("--max-cycles", type=int, default=1, help="cycles scored per run (default 1)")
    ap.add_argument("--settle-cycles", type=int, default=0, help="cycles run before scoring (default 0)")
    ap.add_argument("--scheduler", default="serial", help="serial (default), dask, or a scheduler address")
    ap.add_argument(
        "--free-springs",
        action="store_true",
        help="also fit the poppet spring rates and their growth per turn, per direction (default off)",
    )
    ap.add_argument(
        "--free-presliding",
        action="store_true",
        help="also fit the rod seal's presliding stiffness (start 100 N/mm; default off: the file's value)",
    )
    ap.add_argument(
        "--free-ramps",
        action="store_true",
        help="also fit the width of each poppet's opening, ramp_bar (start 0.5 bar; default off)",
    )
    ap.add_argument(
        "--free-needles",
        action="store_true",
        help="also fit each needle's transition pressure and area exponent (start: the chart fit; default off)",
    )
    ap.add_argument(
        "--free-gas-volume",
        action="store_true",
        help="also fit the reservoir's gas volume at rest (start 15 cm^3; default off)",
    )
    ap.add_argument(
        "--hold-friction",
        action="store_true",
        help="keep the seal friction at the file's value (a second stage after a fit that wrote it; default off)",
    )
    ap.add_argument(
        "--from-file",
        action="store_true",
        help="start from the values in dampers/ttx25.toml (a further stage of an earlier fit), "
        "not from the chart fit and round values (default off)",
    )
    ap.add_argument("--write", action="store_true", help="write the fitted values into dampers/ttx25.toml")
    a = ap.parse_args(argv)
    runs = ttx_runs()
    if not runs:
        print("TTX25 runs not found (../shared/data/dyno/ohlins_ttx25/runs): nothing to do")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        c = Path(tmp) / "campaign.toml"
        c.write_text(campaign_text(UNIT, runs[0].parent, True))
        camp = cal.read_campaign_runs(c)
        params = PARAMS + SPRINGS if a.free_springs else PARAMS
        if a.free_presliding:
            params = params + PRESLIDING
        if a.free_ramps:
            params = params + RAMPS
        if a.free_needles:
            params = params + NEEDLES
        if a.free_gas_volume:
            params = params + GAS
        if a.hold_friction:
            params = tuple(p for p in params if not p.startswith("friction."))
        fit = cal.FitOptions(
            params=params,
            fit_offset=True,
            scheduler=None if a.scheduler == "dask" else a.scheduler,
            max_nfev=a.max_nfev,
            progress=True,
        )
        t0 = time.perf_counter()
        c_obj = cal.Calibration(
            UNIT,
            {} if a.from_file else start_overrides(params),
            read=cal.ReadOptions(max_cycles=a.max_cycles, settle_cycles=a.settle_cycles),
            fit=fit,
        )
        res = c_obj.prepare(camp["runs"]).fit()
        wall = time.perf_counter() - t0
        changes = peak_changes(c_obj, c_obj.train)
    print(f"\nfit on {len(runs)} runs; max_nfev {a.max_nfev}; max_cycles {a.max_cycles}; {wall:.0f} s")
    print(f"rod: {res.settings.get('rod')}")
    for k, v in res.parameters.items():
        iv = res.intervals[k]
        print(
            f"  {k:40s} {v:10.5g}  [{iv['low']:.4g}, {iv['high']:.4g}]  start {res.nominal[k]:.5g}"
            f"{'  !' if res.flags.get(k) else ''}"
        )
    print(f"  delay {res.delay_s * 1e3:.2f} ms, offset {res.offset_N:+.2f} N")
    print(f"\n{'run':32s} {'RMSE':>7s} {'rSD':>8s}   FVC: {'RMSE':>7s} {'rSD':>8s}")
    for m, f in zip(res.metrics["train"], res.fvc_metrics["train"]):
        print(
            f"{m['run']:32s} {m['rmse_N']:7.1f} {m['radial_sd']:8.4f}        {f['rmse_N']:7.1f} {f['radial_sd']:8.4f}"
        )
    print("\npeak changes between HS settings (N), model / data:")
    for k, d in changes.items():
        print(
            f"  {k}: compression {d['comp_model']:+.1f} / {d['comp_data']:+.1f}, "
            f"rebound {d['reb_model']:+.1f} / {d['reb_data']:+.1f}"
        )
    if a.write:
        write_back(res.parameters)
        print(f"wrote the fitted values into {UNIT}")
    return 0


def write_back(values: dict) -> None:
    """Write *values* (key path -> value) into ``dampers/ttx25.toml``, comments kept."""
    import tomllib

    from damperlab.io.toml import toml_update

    text = UNIT.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    for k, v in values.items():
        node = data
        *head, leaf = Definition.resolve(k).split(".")
        for part in head:
            node = node[part]
        node[leaf] = float(f"{v:.5g}")
    UNIT.write_text(toml_update(text, data))
    Definition.load(UNIT)  # validates


if __name__ == "__main__":
    sys.exit(main())
