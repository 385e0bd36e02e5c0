# SPDX-License-Identifier: Apache-2.0
"""The TTX template against the manufacturer's damping chart (Öhlins' digitised curves).

Reads ``data/dyno/ohlins_ttx25/manufacturer/ohlins_digitized_curves_long.csv`` from
the shared folder at run time (lbf against in/s; rebound forces negative: magnitudes
are compared; a setting ``LS<a>_HS<b>`` holds the LS clicks of both needles and the
HS turns of both poppets).  The model's chart force is

    F_chart(v) = |quasi_static_force(v, friction=False) - gas_force()|

of ``Damper.load(FILE, overrides)`` with the curve's setting as adjuster overrides.

It fits, with ``scipy.optimize.least_squares``, only the adjuster laws (per direction:
needle area per click and exponent, poppet preload at 0 turns and per turn) and three
shared values (the needles' transition pressure, the poppets' spring rate at 0 turns
and its growth per turn), then prints each curve's error

    e = sqrt(mean((F_model - F_chart)^2 over the points with v >= 1 in/s)) / max |F_chart|

(the chart's (0, 0) point is below 1 in/s), refits without the curves LS 0 HS 2 and
HS 4 LS 10 (both directions) and prints their prediction errors, and draws a figure
into ``--out`` (never committed: it is made from the chart).  Targets: every curve
within 10 %, the held-out ones within 15 %.

The fit evaluates the model on 10 speeds per curve (log-spaced over the curve's span)
and interpolates in log v; the printed errors evaluate the model at every chart point.
``--write`` writes the all-curve fit back into the definition file (its values and
nothing else).

    python benchmarks/bench_ttx_chart.py --out /tmp/ttx_chart [--write] [--max-nfev 40]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FILE = HERE.parent / "dampers" / "ttx25_catalogue.toml"
CHART = ("data", "dyno", "ohlins_ttx25", "manufacturer", "ohlins_digitized_curves_long.csv")
LBF = 4.4482216152605  # N per lbf
INS = 0.0254  # m/s per in/s
HELD_OUT = ("LS0_HS2", "HS4_LS10")
V_MIN_IN_S = 1.0
TARGET_ALL, TARGET_HELD = 0.10, 0.15

# (key, transform): "log" keys are fitted in log space.  The last three are shared:
# each is written to both directions' tables.
PER_DIR = (
    ("needle_{d}", "area_per_click_mm2", "log"),
    ("needle_{d}", "area_exponent", "lin"),
    ("poppet_{d}", "preload_N", "log"),
    ("poppet_{d}", "preload_per_turn_N", "log"),
)
SHARED = (
    ("needle", "transition_pressure_bar", "log"),
    ("poppet", "spring_rate_N_per_mm", "log"),
    ("poppet", "spring_rate_growth_per_turn", "lin"),
)
BOUNDS = {
    "area_per_click_mm2": (1e-4, 20.0),
    "area_exponent": (0.3, 2.0),
    "preload_N": (0.2, 500.0),
    "preload_per_turn_N": (0.01, 500.0),
    "transition_pressure_bar": (0.01, 50.0),
    "spring_rate_N_per_mm": (0.05, 1e4),
    "spring_rate_growth_per_turn": (0.0, 3.0),
}


def shared_dir():
    env = os.environ.get("DAMPERLAB_SHARED")
    if env:
        return Path(env)
    for p in HERE.parents:
        if (p / "shared").is_dir():
            return p / "shared"
    return None


def read_chart(path):
    """``[{direction, setting, ls, hs, v (m/s), F (N, magnitude)}]``, one per curve, points in file order."""
    curves = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            s = row["setting"].split("(")[0]
            c = curves.setdefault((row["direction"], s), {"v": [], "F": []})
            c["v"].append(float(row["velocity_in_per_s"]) * INS)
            c["F"].append(abs(float(row["force_lbf"])) * LBF)
    out = []
    for (direction, s), c in sorted(curves.items()):
        m = re.fullmatch(r"(LS|HS)(\d+)_(LS|HS)(\d+)", s)
        if not m:
            raise ValueError(f"{path}: setting {s!r} is not LS<n>_HS<n> or HS<n>_LS<n>")
        vals = {m.group(1): int(m.group(2)), m.group(3): int(m.group(4))}
        out.append(
            dict(
                direction=direction, setting=s, ls=vals["LS"], hs=vals["HS"], v=np.asarray(c["v"]), F=np.asarray(c["F"])
            )
        )
    return out


def setting_overrides(ls, hs):
    """The chart's setting as adjuster overrides: LS clicks on both needles, HS turns on both poppets."""
    return {
        "adjusters.lsc_clicks": ls,
        "adjusters.lsr_clicks": ls,
        "adjusters.hsc_turns": hs,
        "adjusters.hsr_turns": hs,
    }


def chart_force(damper, direction, v):
    """``|quasi_static_force(-v or +v, friction=False) - gas_force()|`` (N) at speeds ``v`` (m/s)."""
    from damperlab.model import Damper  # noqa: F401  (the caller passes a Damper)

    s = -1.0 if direction == "compression" else 1.0
    return np.abs(damper.quasi_static_force(s * np.asarray(v), friction=False) - damper.gas_force())


def curve_errors(file, curves, overrides=None):
    """``{(direction, setting): e}`` of a definition file at every chart point with v >= 1 in/s."""
    from damperlab.model import Damper

    out = {}
    for c in curves:
        d = Damper.load(file, {**(overrides or {}), **setting_overrides(c["ls"], c["hs"])})
        sel = c["v"] >= V_MIN_IN_S * INS
        Fm = chart_force(d, c["direction"], c["v"][sel])
        out[(c["direction"], c["setting"])] = math.sqrt(np.mean((Fm - c["F"][sel]) ** 2)) / c["F"].max()
    return out


def param_names():
    names = []
    for d in ("c", "r"):
        for tbl, key, tr in PER_DIR:
            names.append((f"valves.{tbl.format(d=d)}.{key}", tr))
    for tbl, key, tr in SHARED:
        names.append((f"valves.{tbl}_*.{key}", tr))
    return names


def to_overrides(p):
    ov = {}
    for (name, tr), x in zip(param_names(), p):
        val = float(math.exp(x) if tr == "log" else x)
        for d in ("c", "r"):
            ov[name.replace("*", d)] = val
    return ov


def initial(file):
    from damperlab.definition import Definition

    data = Definition.load(file).data
    p = []
    for name, tr in param_names():
        _, tbl, key = name.split(".")
        val = data["valves"][tbl.replace("*", "c")][key]
        p.append(math.log(val) if tr == "log" else val)
    return np.asarray(p)


def bounds():
    lo, hi = [], []
    for name, tr in param_names():
        a, b = BOUNDS[name.split(".")[-1]]
        lo.append(math.log(a) if tr == "log" else a)
        hi.append(math.log(b) if tr == "log" else b)
    return np.asarray(lo), np.asarray(hi)


def fit(file, curves, p0, max_nfev):
    """Least squares over the curves' points, the model on 10 speeds per curve."""
    from scipy.optimize import least_squares

    from damperlab.model import Damper

    grids = {}
    for c in curves:
        sel = c["v"] >= V_MIN_IN_S * INS
        vs = c["v"][sel]
        grids[(c["direction"], c["setting"])] = (np.geomspace(vs.min(), vs.max(), 10), vs, c["F"][sel], c["F"].max())
    settings = sorted({(c["ls"], c["hs"]) for c in curves})

    def residuals(p):
        ov = to_overrides(p)
        r = []
        for ls, hs in settings:
            try:
                d = Damper.load(file, {**ov, **setting_overrides(ls, hs)})
            except Exception:  # a trial outside a key's range: a large, finite residual
                return np.full(sum(len(g[1]) for g in grids.values()), 10.0)
            for c in curves:
                if (c["ls"], c["hs"]) != (ls, hs):
                    continue
                vg, vs, F, Fmax = grids[(c["direction"], c["setting"])]
                Fg = chart_force(d, c["direction"], vg)
                Fm = np.interp(np.log(vs), np.log(vg), Fg)
                r.append((Fm - F) / Fmax / math.sqrt(len(vs)))
        return np.concatenate(r)

    lo, hi = bounds()
    res = least_squares(
        residuals,
        np.clip(p0, lo + 1e-9, hi - 1e-9),
        bounds=(lo, hi),
        method="trf",
        x_scale=1.0,
        diff_step=1e-3,
        max_nfev=max_nfev,
    )
    return res.x, res


def write_back(file, ov):
    """Replace ``key = value`` of each override in its ``[valves.<name>]`` table, keeping comments."""
    text = Path(file).read_text(encoding="utf-8")
    for path, val in ov.items():
        _, tbl, key = path.split(".")
        sec = re.search(rf"^\[valves\.{tbl}\]\s*$", text, re.M)
        if not sec:
            raise KeyError(f"{file}: no [valves.{tbl}] table")
        nxt = re.compile(r"^\[", re.M).search(text, sec.end())
        end = nxt.start() if nxt else len(text)
        body = text[sec.end() : end]
        new, n = re.subn(
            rf"^({re.escape(key)}\s*=\s*)[-+0-9.eE]+",
            lambda m: m.group(1) + f"{val:.5g}",  # noqa: B023 - used at once
            body,
            count=1,
            flags=re.M,
        )
        if n != 1:
            raise KeyError(f"{file}: [valves.{tbl}] has no {key}")
        text = text[: sec.end()] + new + text[end:]
    Path(file).write_text(text, encoding="utf-8")


def print_errors(tag, errs, held=()):
    print(f"== {tag}: worst {100 * max(errs.values()):.1f} %")
    for (direction, s), e in sorted(errs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        mark = "  (held out)" if s in held else ""
        print(f"  {direction:12s} {s:9s} {100 * e:5.1f} %{mark}")


def figure(file, curves, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from damperlab.model import Damper

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, group in zip(axes, ("LS0_", "HS4_")):
        for c in curves:
            if not c["setting"].startswith(group):
                continue
            s = -1 if c["direction"] == "compression" else 1
            d = Damper.load(file, setting_overrides(c["ls"], c["hs"]))
            vg = np.linspace(0.0, c["v"].max(), 40)[1:]
            (line,) = ax.plot(s * c["v"] / INS, s * c["F"] / LBF, ".", ms=3)
            ax.plot(
                s * vg / INS,
                s * chart_force(d, c["direction"], vg) / LBF,
                "-",
                color=line.get_color(),
                label=c["setting"] if c["direction"] == "rebound" else None,
            )
        ax.set_xlabel("velocity (in/s, + rebound)")
        ax.set_ylabel("force (lbf, + rebound)")
        ax.set_title(f"{group.rstrip('_')} sweep: chart (dots), model (lines)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "ttx_chart.png", dpi=110)
    print(f"figure: {out / 'ttx_chart.png'}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the figure (not committed)")
    ap.add_argument("--file", type=Path, default=FILE, help="definition to fit (default: dampers/ttx25_catalogue.toml)")
    ap.add_argument("--max-nfev", type=int, default=40, help="least-squares evaluations per fit (default 40)")
    ap.add_argument("--write", action="store_true", help="write the all-curve fit back into --file")
    ap.add_argument("--no-fit", action="store_true", help="only print the errors of --file as it is")
    a = ap.parse_args(argv)
    sh = shared_dir()
    path = sh.joinpath(*CHART) if sh else None
    if not path or not path.is_file():
        print("bench_ttx_chart: the shared chart data are not available; nothing to do")
        return 0
    curves = read_chart(path)
    print(f"{len(curves)} curves from {path.name}; file {a.file}")
    if a.no_fit:
        print_errors("file as committed", curve_errors(a.file, curves))
        figure(a.file, curves, a.out)
        return 0
    p0 = initial(a.file)
    p_all, res = fit(a.file, curves, p0, a.max_nfev)
    ov_all = to_overrides(p_all)
    e_all = curve_errors(a.file, curves, ov_all)
    print_errors(f"fit to all {len(curves)} curves ({res.nfev} evaluations)", e_all)
    for k, v in ov_all.items():
        print(f"  {k} = {v:.5g}")
    train = [c for c in curves if c["setting"] not in HELD_OUT]
    p_ho, res_ho = fit(a.file, train, p_all, a.max_nfev)
    e_ho = curve_errors(a.file, curves, to_overrides(p_ho))
    print_errors(f"fit without {', '.join(HELD_OUT)} ({res_ho.nfev} evaluations)", e_ho, HELD_OUT)
    worst_all = max(e_all.values())
    worst_held = max(e for (d, s), e in e_ho.items() if s in HELD_OUT)
    print(
        f"all curves: worst {100 * worst_all:.1f} % (target {100 * TARGET_ALL:.0f} %): "
        f"{'met' if worst_all <= TARGET_ALL else 'MISSED'}"
    )
    print(
        f"held out: worst {100 * worst_held:.1f} % (target {100 * TARGET_HELD:.0f} %): "
        f"{'met' if worst_held <= TARGET_HELD else 'MISSED'}"
    )
    if a.write:
        write_back(a.file, ov_all)
        print(f"wrote the all-curve fit into {a.file}")
    figure(a.file, curves, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
