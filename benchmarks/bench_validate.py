# SPDX-License-Identifier: Apache-2.0
"""Benchmark: leave-one-run-out validation on the six Öhlins TTX25 dyno runs.

Reads the runs from ../shared/data/dyno/ohlins_ttx25/runs (never copied into
the repository; the benchmark exits with a message when they are absent).  A
campaign is written to a temporary folder: the gas preload comes from the psi
in each file name (gauge psi, 1 psi = 0.0689476 bar), the high- and low-speed
adjuster positions are settings (metadata with ``setting = true`` for a
definition without an ``[adjusters]`` table, or ``adjusters.*`` keys with
``--adjusters``).  Each run is held out in turn; the physical model is fitted
to the other five (shared values; the rod diameter too, since the training
runs have two or more gas preloads) and predicts it; the FVC is built from the
training runs with the same adjuster setting.  With ``--mode setting`` every run
of one adjuster setting is held out at once (four folds on these runs): no
training run has the held-out setting, so there is no FVC, and the physical
model predicts a setting it never saw through its adjuster laws.

Prints per run: physical and FVC RMSE and radial SD, their ratios, the run's
repeatability floor (its own mean cycle, over all its whole cycles after the first) and the physical RMSE as a fraction
of the run's force range.  Targets: on the three HS 1/1 LS 18/18 runs,
physical radial SD <= 0.6 x the FVC's and a lower RMSE on each; on the three
runs whose setting is unique, physical RMSE within 15 % of the run's force
range.  It prints whether each is met; it never asserts.

    python benchmarks/bench_validate.py [--damper dampers/ttx25_generic.toml] [--max-nfev N]
        [--params K1,K2,...] [--max-cycles N] [--scheduler serial|ADDRESS] [--adjusters]
        [--set KEY=VALUE ...] [--chart-start] [--mode run|setting]
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _paths import ttx_runs  # noqa: E402
from damperlab import calibrate as cal  # noqa: E402

PSI_BAR = 0.0689476
PARAMS = (
    "K1",
    "K2",
    "K3",
    "K4",
    "ScaleAch1",
    "ScaleAch2",
    "leakageGap",
    "friction.coulomb_N",
    "friction.presliding_stiffness_N_per_mm",
)


def campaign_text(damper, data_dir, adjusters):
    hs = 'key = "adjusters.hsc_turns"' if adjusters else "setting = true"
    ls = 'key = "adjusters.lsc_clicks"' if adjusters else "setting = true"
    hr = 'key = "adjusters.hsr_turns"' if adjusters else "setting = true"
    lr = 'key = "adjusters.lsr_clicks"' if adjusters else "setting = true"
    return "\n".join(
        [
            "[campaign]",
            f'damper = "{damper}"',
            f'data_dir = "{data_dir}"',
            'glob = "*.csv"',
            "",
            "[campaign.pattern]",
            r"regex = 't(?P<trial>\d+)_(?P<hsc>\d+)_(?P<hsr>\d+)_(?P<lsc>\d+)_(?P<lsr>\d+)_s(?P<speed>\d+)_n(?P<n>\d+)_(?P<psi>\d+)psi'",
            "[campaign.pattern.fields.psi]",
            'key = "gas.preload_bar_gauge"',
            f"scale = {PSI_BAR}",
            "[campaign.pattern.fields.hsc]",
            hs,
            "[campaign.pattern.fields.hsr]",
            hr,
            "[campaign.pattern.fields.lsc]",
            ls,
            "[campaign.pattern.fields.lsr]",
            lr,
            "",
        ]
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--damper", default=str(ROOT / "dampers" / "ttx25_generic.toml"))
    ap.add_argument("--adjusters", action="store_true", help="the damper has an [adjusters] table")
    ap.add_argument("--params", default=",".join(PARAMS))
    ap.add_argument("--max-nfev", type=int, default=10)
    ap.add_argument("--max-cycles", type=int, default=4)
    ap.add_argument("--settle-cycles", type=int, default=1)
    ap.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="RUN.csv",
        help="hold out only these runs, one fold each (folds in separate processes; default: every run)",
    )
    ap.add_argument(
        "--mode",
        choices=("run", "setting"),
        default="run",
        help="leave one run out (default) or one adjuster setting out (every run of it at once; --only is ignored)",
    )
    ap.add_argument("--scheduler", default="serial")
    ap.add_argument(
        "--starts",
        type=int,
        default=1,
        help="least-squares starts per fold: the start point plus a seeded Latin hypercube (default 1)",
    )
    ap.add_argument(
        "--radial-weight",
        type=float,
        default=0.0,
        help="weight of the loop-shape (radial) residuals beside the force residuals (default 0: force only)",
    )
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="change the definition for every run"
    )
    ap.add_argument(
        "--chart-start",
        action="store_true",
        help="start every fold from bench_ttx_dyno.py's start point (the chart fit, round values), not from the file",
    )
    a = ap.parse_args()
    runs = ttx_runs()
    if not runs:
        print("TTX25 runs not found (../shared/data/dyno/ohlins_ttx25/runs): nothing to do")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        c = Path(tmp) / "campaign.toml"
        c.write_text(campaign_text(Path(a.damper).resolve(), runs[0].parent, a.adjusters))
        fit = cal.FitOptions(
            params=tuple(p for p in a.params.split(",") if p),
            fit_offset=True,
            scheduler=None if a.scheduler == "dask" else a.scheduler,
            max_nfev=a.max_nfev,
            radial_weight=a.radial_weight,
            starts=a.starts,
            progress=True,
        )
        overrides = {}
        if a.chart_start:
            from bench_ttx_dyno import start_overrides

            overrides.update(start_overrides(fit.params))
        for kv in a.set:
            k, _, v = kv.partition("=")
            try:
                overrides[k] = float(v)
            except ValueError:
                overrides[k] = v
        t0 = time.perf_counter()
        rows = []
        for hold in (a.only if a.mode == "run" else []) or [None]:
            rows += cal.validate(
                c,
                holdout=[(runs[0].parent / hold, {})] if hold else (),
                mode=a.mode,
                overrides=overrides or None,
                read=cal.ReadOptions(max_cycles=a.max_cycles, settle_cycles=a.settle_cycles),
                fit=fit,
                out_dir=a.out,
                report=bool(a.out),
                bands=False,
            )["runs"]
        res = {"runs": rows}
        wall = time.perf_counter() - t0
    # the floor over every whole cycle of the run (the scored cycles may be fewer than two)
    floors = {}
    for r in res["runs"]:
        whole = cal.prepare_run(r["file"], settle_cycles=1, overrides=r["settings"])
        floors[r["run"]] = cal.repeatability_floor(whole)
    print(
        f"\n{a.damper}; params {a.params}; max_nfev {a.max_nfev}; max_cycles {a.max_cycles}; "
        f"settle_cycles {a.settle_cycles}; starts {a.starts}; radial_weight {a.radial_weight:g}; "
        f"overrides {overrides}; {wall:.0f} s\n"
    )
    hdr = (
        f"{'run':32s} {'phys RMSE':>9s} {'FVC RMSE':>9s} {'ratio':>6s} {'phys rSD':>9s} {'FVC rSD':>9s} "
        f"{'ratio':>6s} {'floor RMSE':>10s} {'floor rSD':>9s} {'phys/range':>10s}"
    )
    print(hdr)
    met = []
    for r in res["runs"]:
        p, f, fl = r["physical"], r["fvc"], floors[r["run"]]
        rr = p["rmse_N"] / f["rmse_N"] if f else None
        rs = p["radial_sd"] / f["radial_sd"] if f else None
        rel = p["rmse_N"] / r["force_range_N"]
        print(
            f"{r['run']:32s} {p['rmse_N']:9.1f} {f['rmse_N'] if f else float('nan'):9.1f} "
            f"{rr if rr else float('nan'):6.2f} {p['radial_sd']:9.4f} "
            f"{f['radial_sd'] if f else float('nan'):9.4f} {rs if rs else float('nan'):6.2f} "
            f"{fl['rmse_N'] if fl['rmse_N'] is not None else float('nan'):10.1f} "
            f"{fl['radial_sd'] if fl['radial_sd'] is not None else float('nan'):9.4f} {rel:10.3f}"
        )
        base = "_1_1_18_18_" in r["run"] and a.mode == "run"  # leaving a setting out leaves no FVC
        if base:
            ok = f is not None and rs <= 0.6 and rr < 1.0
            met.append((r["run"], "rSD <= 0.6 x FVC and lower RMSE", ok))
        else:
            met.append((r["run"], "RMSE <= 15 % of range", rel <= 0.15))
        print(f"{'':32s} fvc: {r['fvc_source']}")
        print(f"{'':32s} fitted: {json.dumps({k: round(v, 4) for k, v in r['parameters'].items()})}")
    print()
    for run, what, ok in met:
        print(f"target {what:34s} {run:32s} {'met' if ok else 'NOT met'}")
    print(json.dumps({"rod": res["runs"][0]["rod"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
