"""The ``damperlab`` command line: thin, parses arguments, calls the API, prints.

Flags map one-to-one onto keyword arguments of the function each subcommand
calls (``--cycles`` -> ``cycles``).  ``--json`` prints one JSON object on
stdout; human-readable tables and progress go to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import textwrap
from pathlib import Path

import numpy as np

from . import outputs
from .errors import DamperlabError


def _eprint(*a):
    print(*a, file=sys.stderr)


def _json(obj):
    def conv(o):
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, Path):
            return str(o)
        if isinstance(o, float) and not math.isfinite(o):
            return None
        raise TypeError(f"not JSON serialisable: {type(o)}")
    print(json.dumps(obj, default=conv, allow_nan=False))


def _emit(res: dict, as_json: bool):
    """One JSON object on stdout, or a key/value table on stderr."""
    if as_json:
        _json(res)
    else:
        for k, v in res.items():
            _eprint(f"{k:28s} {v}")


# ---------------------------------------------------------------- option values
# Each option value is checked against its physical meaning here, so a bad flag
# fails before any work with a message that names the flag (argparse adds it).
from .dyno import MAX_PEAK_VELOCITY_M_S, MIN_SAMPLES_PER_CYCLE  # noqa: E402  (one place for the bounds)

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d{1,9}")


def _number(text):
    """A finite float written with ASCII numerals (``float()`` also reads Arabic-Indic digits)."""
    s = str(text).strip()
    if not s.isascii() or not _NUMBER.fullmatch(s):
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}")
    v = float(s)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _integer(text):
    s = str(text).strip()
    if not s.isascii() or not _INTEGER.fullmatch(s):
        raise argparse.ArgumentTypeError(f"expected an integer of at most 9 digits, got {text!r}")
    return int(s)


def _int_range(lo, hi=None, why=""):
    """An argparse type: an integer in ``[lo, hi]``."""
    def parse(text):
        v = _integer(text)
        if v < lo or (hi is not None and v > hi):
            rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"must be {rng}{why}, got {v}")
        return v
    return parse


def _float_range(lo=None, hi=None, lo_open=False, hi_open=False, why=""):
    """An argparse type: a finite float within the given (open or closed) bounds."""
    def parse(text):
        v = _number(text)
        bad = ((lo is not None and (v < lo or (lo_open and v == lo)))
               or (hi is not None and (v > hi or (hi_open and v == hi))))
        if bad:
            rng = ("(" if lo_open else "[") + f"{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}" \
                + (")" if hi_open else "]")
            raise argparse.ArgumentTypeError(f"must be in {rng}{why}, got {text!r}")
        return v
    return parse


_positive = _float_range(0.0, lo_open=True)
_CYCLES = _int_range(1, 1000)
_SETTLE = _int_range(0, 1000)
_SPC = _int_range(MIN_SAMPLES_PER_CYCLE, 100000, why=" (the loop's peak and area need >= 20 samples a cycle)")
_rtol = _float_range(0.0, 0.1, lo_open=True, hi_open=True, why=" (relative tolerance)")


def _floats(text):
    try:
        vals = [_number(x) for x in text.split(",") if x.strip()]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of finite numbers, got {text!r}") from None
    if not vals:
        raise argparse.ArgumentTypeError(f"expected at least one number, got {text!r}")
    return vals


def _dp_list(text):
    vals = _floats(text)
    if any(v < 0 for v in vals):
        raise argparse.ArgumentTypeError(f"pressure differences must be >= 0 bar, got {text!r}")
    return vals


def _sine(text):
    try:
        a, f = text.split("@")
        amp, freq = _number(a), _number(f)
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"--sine takes AMP_MM@FREQ_HZ, e.g. 15@6, got {text!r}") from None
    if amp <= 0 or freq <= 0:
        raise argparse.ArgumentTypeError(f"amplitude and frequency must be > 0, got {text!r}")
    v_pk = 2 * math.pi * freq * amp * 1e-3
    if v_pk > MAX_PEAK_VELOCITY_M_S:
        raise argparse.ArgumentTypeError(
            f"{text!r} has a peak velocity of {v_pk:.3g} m/s, above {MAX_PEAK_VELOCITY_M_S:g} m/s "
            "(2 pi f A; beyond any dyno and the valve data)")
    return amp, freq


def _load(args):
    from .model import Damper
    return Damper.load(args.file, getattr(args, "set", None) or None)


# ---------------------------------------------------------------- commands
def cmd_simulate(args):
    from . import dyno
    from .report.plot import loops
    for path in (args.out, args.plot):
        if path:
            outputs.check_file(path, "simulate", args.force)  # refuse before the run, not after
    d = _load(args)
    amp, freq = args.sine
    spec = dyno.RunSpec(0, amp, freq, "mid", offset_override_mm=args.offset_mm)
    run = dyno.run_sine(d, spec, settle_cycles=args.settle_cycles, cycles=args.cycles,
                        samples_per_cycle=args.samples_per_cycle, rtol=args.rtol, atol_bar=args.atol_bar)
    s = dict(run.summary)
    s["damper"] = d.name
    if args.out:
        from .io.measured import write_run_csv
        with outputs.output_file(args.out, "simulate", args.force) as tmp:
            write_run_csv(tmp, run.t, run.x, run.v, run.F, extra=run.result.pressure_columns(run.rec))
        s["csv"] = args.out
    if args.plot:
        with outputs.output_file(args.plot, "simulate", args.force) as tmp:
            loops.loop_pair(run.x, run.F, run.v, tmp, title=f"{d.name}: {amp:g} mm @ {freq:g} Hz")
        s["plot"] = args.plot
    _emit(s, args.json)
    return 0


def cmd_dyno(args):
    from . import dyno
    d = _load(args)
    res = dyno.run(d, args.program, out_dir=args.out, settle_cycles=args.settle_cycles, cycles=args.cycles,
                   samples_per_cycle=args.samples_per_cycle, plots=not args.no_plots, progress=True,
                   rtol=args.rtol, atol_bar=args.atol_bar, force=args.force)
    keys = ["name", "amplitude_mm", "frequency_hz", "offset_mm", "peak_force_rebound_N",
            "peak_force_compression_N", "peak_velocity_m_s", "csv"]
    out = {"damper": d.name, "runs": [{k: r.summary.get(k) for k in keys} | {
        "energy_balance_rel_error": r.summary["energy_balance_rel_error"],
        "oil_mass_drift_rel": r.summary["oil_mass_drift_rel"],
        "min_pressure_bar": r.summary["min_pressure_bar"], "cavitation": r.summary["cavitation"],
        "fvc_vs_model": r.summary["fvc_vs_model"]} for r in res.runs],
        "report": str(res.report) if res.report else None, "wall_time_s": res.wall_time_s}
    _eprint(f"{'run':28s} {'v_pk m/s':>9s} {'F_reb N':>8s} {'F_comp N':>9s} {'FVC rSD':>8s}")
    for r in res.runs:
        s = r.summary
        _eprint(f"{s['name']:28s} {s['peak_velocity_m_s']:9.3f} {s['peak_force_rebound_N']:8.0f} "
                f"{s['peak_force_compression_N']:9.0f} {s['fvc_vs_model']['radial_sd']:8.4f}")
    _eprint(f"{len(res.runs)} runs in {res.wall_time_s:.2f} s; report: {res.report}")
    if args.json:
        _json(out)
    return 0


def cmd_stack(args):
    from . import shimstack
    res = shimstack.evaluate(args.file, valve=args.valve, dp_bar=args.dp_bar)
    if args.plot:
        from .report.plot import stack as pstack
        st = shimstack.select_stack(args.file, args.valve)
        pstack.plot_stack(st, shimstack.lift_table(st), args.plot, args.dp_bar)
        res["plot"] = args.plot
    if args.json:
        _json(res)
    else:
        _eprint(f"{'dp (bar)':>9s} {'lift (mm)':>10s} {'area (mm2)':>11s} {'max stress (MPa)':>17s}")
        for i, dp in enumerate(res["dp_bar"]):
            _eprint(f"{dp:9.3g} {res['lift_mm'][i]:10.4f} {res['flow_area_mm2'][i]:11.3f} "
                    f"{res['max_stress_MPa'][i]:17.0f}")
        _eprint("breakpoints (bar): " + ", ".join(f"{b:.3g}" for b in res["breakpoints_bar"]))
        for w in res["warnings"]:
            _eprint("warning: " + w)
    return 0


def cmd_fvc_build(args):
    from . import fvc
    if not (args.measured or args.from_dyno or args.curves or args.damper):
        raise DamperlabError("give --measured RUN.csv ..., --from-dyno DIR, --damper CAMPAIGN.toml "
                             "or --curves FILE")
    fv = fvc.build(measured=args.measured, from_dyno=args.from_dyno, damper=args.damper,
                   overrides=args.set, gas_force_N=args.gas_force_N, curves=args.curves,
                   setting=args.setting, columns=args.columns,
                   warn=lambda w: _eprint("warning: " + w))
    return _fvc_out(fv, args)


def cmd_fvc_import(args):
    from .fvc import FVC
    return _fvc_out(FVC.from_curves(args.curves, args.setting), args)


def _fvc_out(fv, args):
    with outputs.output_file(args.out, "fvc", args.force) as tmp:
        fv.to_csv(tmp)
    res = {"fvc": args.out, "velocity_mm_s": fv.velocity_mm_s, "force_N": fv.force_N,
           "gas_force_N": fv.gas_force_N, "gas_force_source": fv.meta.get("gas_force_source"),
           "gas_removed": fv.meta.get("gas_removed")}
    if args.json:
        _json(res)
    else:
        _eprint(f"FVC with {len(fv.velocity_mm_s)} points written to {args.out} "
                f"(gas force: {fv.meta.get('gas_force_source')})")
    return 0


def cmd_compare(args):
    from . import compare
    res = compare.compare(args.file, args.measured, overrides=args.set, fvc_path=args.fvc, out_dir=args.out,
                          columns=args.columns, curves=args.curves, setting=args.setting)
    for w in res.pop("warnings", []):
        _eprint("warning: " + w)
    if args.json:
        _json(res)
    else:
        for k in ("physical", "fvc"):
            if res.get(k):
                _eprint(f"{k:9s} MAE {res[k]['mae_N']:8.1f} N  RMSE {res[k]['rmse_N']:8.1f} N  "
                        f"radial SD {res[k]['radial_sd']:.4f}")
    return 0


def cmd_road(args):
    from . import compare
    res = compare.road(args.file, args.input, overrides=args.set, out_dir=args.out, columns=args.columns,
                       cutoff_hz=args.cutoff_hz)
    _emit(res, args.json)
    return 0


def cmd_calibrate(args):
    from . import calibrate
    params = [p.strip() for p in args.params.split(",") if p.strip()] if args.params else \
        list(calibrate.DEFAULT_PARAMS)
    hold_ov = {}
    for item in args.holdout_set or []:
        if "=" not in item:
            raise DamperlabError(f"--holdout-set {item!r}: must read KEY=VALUE")
        from .definition import parse_value
        k, v = item.split("=", 1)
        hold_ov[k.strip()] = parse_value(v.strip())
    res = calibrate.calibrate(
        args.file, [(p, {}) for p in args.measured], holdout=[(p, dict(hold_ov)) for p in args.holdout or []],
        params=params, overrides=args.set, columns=args.columns, sample_rate_hz=args.sample_rate_hz,
        cutoff_hz=args.cutoff_hz, settle_cycles=args.settle_cycles, radial_weight=args.radial_weight,
        fit_delay=not args.no_delay, fit_offset=args.fit_offset, starts=args.starts, seed=args.seed, scheduler=args.scheduler,
        n_workers=args.workers, out_dir=args.out, report=not args.no_report, progress=True)
    out = res.to_dict()
    _eprint(f"{'value':12s} {'nominal':>9s} {'fitted':>10s} {'95% interval':>23s}  status")
    for k, v in res.parameters.items():
        iv = res.intervals[k]
        _eprint(f"{k:12s} {res.nominal[k]:9.4g} {v:10.5g} [{iv['low']:9.4g}, {iv['high']:9.4g}]  "
                + ("; ".join(res.flags[k]) or "identifiable"))
    for role in ("train", "holdout"):
        for m, f in zip(res.metrics[role], res.fvc_metrics[role]):
            _eprint(f"{role:8s} {m['run']:32s} model RMSE {m['rmse_N']:7.1f} N rSD {m['radial_sd']:.4f} | "
                    f"FVC RMSE {f['rmse_N']:7.1f} N rSD {f['radial_sd']:.4f} | ratio {m['radial_sd_ratio_to_fvc']:.3f}")
    _eprint(f"{res.n_evaluations} evaluations in {res.wall_time_s:.1f} s on {res.scheduler}; "
            f"calibrated file {res.calibrated_file}; report {res.report}")
    if args.json:
        _json(calibrate.jsonable(out))
    return 0


def cmd_export_fmu(args):
    from . import fmu
    platforms = [p.strip() for p in args.platforms.split(",") if p.strip()]
    outputs.check_file(args.out, "export-fmu", args.force)
    with outputs.output_file(args.out, "export-fmu", args.force) as tmp:
        fmu.export(args.file, tmp, fmi_version=args.fmi, platforms=platforms, source=args.source,
                   overrides=args.set or None)
    path = Path(args.out)
    res = {"fmu": str(path), "fmi_version": args.fmi, "platforms": platforms, "source": args.source}
    if args.json:
        _json(res)
    else:
        _eprint(f"FMU (FMI {args.fmi}, ME + CS, {', '.join(platforms)}{', sources' if args.source else ''}) "
                f"written to {path}")
    return 0


def cmd_rig(args):
    from .model import Damper
    from .vehicle import Vehicle, rig, road
    car = Vehicle.load(args.vehicle)
    names = [n.strip() for n in args.damper.split(",") if n.strip()]
    dampers = [Damper.load(n) for n in names]
    inp = road.parse_input(args.input, car, duration_s=args.duration_s, seed=args.seed)
    results = {args.coupling: rig.run(car, dampers, inp, coupling=args.coupling, comm_step_ms=args.comm_step_ms,
                                      input_derivatives=not args.no_input_derivatives,
                                      fmu_dir=Path(args.out) / "fmu")}
    for c in [c.strip() for c in (args.compare or "").split(",") if c.strip() and c.strip() != args.coupling]:
        results[c] = rig.run(car, dampers, inp, coupling=c, comm_step_ms=args.comm_step_ms,
                             fmu_dir=Path(args.out) / "fmu")
    report = rig.write(results, args.out)
    out = dict(results[args.coupling].metrics)
    out["report"] = str(report)
    out["compared"] = {c: {k: r.metrics[k] for k in ("body_acceleration_rms_m_s2",
                                                      "body_acceleration_weighted_rms_m_s2",
                                                      "dynamic_wheel_load_rel_rms", "damper_travel_range_mm",
                                                      "wall_time_s")}
                       for c, r in results.items() if c != args.coupling}
    for c, r in results.items():
        m = r.metrics
        _eprint(f"{c:7s} body acc RMS {m['body_acceleration_rms_m_s2']:.3f} m/s2, Wk {m['body_acceleration_weighted_rms_m_s2']:.3f}"
                f" m/s2, wheel load rel RMS " + " ".join(f"{k} {v:.3f}" for k, v in m["dynamic_wheel_load_rel_rms"].items())
                + f", {m['wall_time_s']:.2f} s")
    _eprint(f"report: {report}")
    if args.json:
        _json(out)
    return 0


# ---------------------------------------------------------------- parser
EXAMPLES = {
    "simulate": "damperlab simulate damper_a --sine 15@6 --cycles 5 --plot loop.png --json",
    "dyno": "damperlab dyno damper_b --program table1 --out dyno_b --json",
    "stack": "damperlab stack dampers/damper_a.toml --valve piston_rebound --dp-bar 0.5,1,2,5,10 --json",
    "fvc": "damperlab fvc build --measured RUN.csv --damper dampers/ttx25_generic.toml "
           "--set gas.preload_bar_gauge=3.447 --out fvc.csv",
    "compare": "damperlab compare dampers/ttx25_generic.toml --set gas.preload_bar_gauge=3.447 "
               "--measured RUN.csv --fvc fvc.csv --out cmp --json",
    "road": "damperlab road damper_b --input road.csv --out road_b --json",
    "calibrate": "damperlab calibrate dampers/ttx25_generic.toml --measured RUN_50psi.csv "
                 "--holdout RUN_150psi.csv --holdout-set gas.preload_bar_gauge=10.342 --out cal --json",
    "export-fmu": "damperlab export-fmu damper_a --fmi 2 --platforms linux64,win64 --source --out damper_a.fmu",
    "rig": "damperlab rig vehicles/passenger_car.toml --damper damper_a,damper_b --coupling native "
           "--input crg:../shared/data/road/belgian_block.crg@3 --duration-s 20 --out rig_bb --json",
}


def _sub(sp, name, help_, func):
    p = sp.add_parser(name, help=help_, description=help_,
                      epilog="example:\n  " + EXAMPLES[name], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(func=func)
    return p


def _common_damper(p):
    p.add_argument("file", help="damper definition (TOML) or a built-in name: damper_a, damper_b")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a definition value by dotted key path (repeatable), e.g. "
                        "gas.preload_bar_gauge=6.9 or K1=1.1")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")


def _force(p):
    p.add_argument("--force", action="store_true",
                   help="write even where files exist that damperlab did not write (they are kept, "
                        "or replaced when they are the output file itself)")


def _solver(p):
    p.add_argument("--rtol", type=_rtol, default=None, help="relative tolerance (default: the definition's)")
    p.add_argument("--atol-bar", type=_float_range(0.0, 10.0, lo_open=True), default=None, help="absolute pressure tolerance, bar")


def build_parser():
    ap = argparse.ArgumentParser(
        prog="damperlab",
        description="Physical, fast damper models: shim stacks, twin-tube hydraulics, virtual dyno.",
        epilog=textwrap.dedent("""\
            examples:
              damperlab dyno damper_a --out dyno_a          # thesis table-1 program, report.html
              damperlab simulate damper_b --sine 8@30 --json
              damperlab stack dampers/damper_a.toml --valve piston_rebound --dp-bar 1,5,20 --json
            """),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--debug", action="store_true", help="show the traceback of an error (any position)")
    sp = ap.add_subparsers(dest="command", required=True)

    p = _sub(sp, "simulate", "simulate one sine run and print its figures of merit", cmd_simulate)
    _common_damper(p)
    p.add_argument("--sine", type=_sine, required=True, metavar="AMP_MM@FREQ_HZ")
    p.add_argument("--offset-mm", type=_number, default=0.0, help="mean position, mm (+ extended)")
    p.add_argument("--cycles", type=_CYCLES, default=5, help="recorded cycles (1-1000)")
    p.add_argument("--settle-cycles", type=_SETTLE, default=3, help="cycles run before recording (0-1000)")
    p.add_argument("--samples-per-cycle", type=_SPC, default=200, help="output samples a cycle (20-100000)")
    p.add_argument("--out", help="CSV of the recorded cycles")
    _force(p)
    p.add_argument("--plot", help="PNG of the force-displacement and force-velocity loops")
    _solver(p)

    p = _sub(sp, "dyno", "run a dyno test program: CSV per run, loop plots, summary.json, report.html",
             cmd_dyno)
    _common_damper(p)
    p.add_argument("--program", default="table1", help="test program (table1: thesis table 1, 16 runs)")
    p.add_argument("--out", required=True, help="output folder")
    _force(p)
    p.add_argument("--cycles", type=_CYCLES, default=5, help="recorded cycles (1-1000)")
    p.add_argument("--settle-cycles", type=_SETTLE, default=3, help="cycles run before recording (0-1000)")
    p.add_argument("--samples-per-cycle", type=_SPC, default=200, help="output samples a cycle (20-100000)")
    p.add_argument("--no-plots", action="store_true")
    _solver(p)

    p = _sub(sp, "stack", "solve a shim stack: lift, flow area and stress at each pressure difference",
             cmd_stack)
    p.add_argument("file", help="stack file ([stack]) or damper definition ([valves.<name>.stack])")
    p.add_argument("--valve", help="valve name in a damper definition, e.g. piston_rebound")
    p.add_argument("--dp-bar", type=_dp_list, default=[0.5, 1, 2, 5, 10], help="comma-separated list, bar")
    p.add_argument("--plot", help="PNG of the lift curve and deflected shapes")
    p.add_argument("--json", action="store_true")

    p = _sub(sp, "fvc", "force-velocity curve (FVC) tables: build from runs", lambda a: a.fvc_func(a))
    fsp = p.add_subparsers(dest="fvc_command", required=True)
    b = fsp.add_parser("build", help="build an FVC by the peak-velocity method (several runs) or from the "
                                     "continuous velocity curve (one run)",
                       epilog="example:\n  " + EXAMPLES["fvc"], formatter_class=argparse.RawDescriptionHelpFormatter)
    b.set_defaults(fvc_func=cmd_fvc_build)
    b.add_argument("--measured", nargs="+", help="measured or simulated run CSVs")
    b.add_argument("--from-dyno", help="output folder of `damperlab dyno` (gas forces from its summary.json)")
    b.add_argument("--damper", help="damper definition whose gas_force() at the runs' preload is removed, "
                                    "or a campaign TOML ([campaign] damper = ..., [[runs]] file, [runs.set])")
    b.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="definition override for --damper, e.g. gas.preload_bar_gauge=3.447 (repeatable)")
    b.add_argument("--gas-force-N", type=_number, default=None,
                   help="gas force removed from every run (N, negative: pushes out); default: from "
                        "--damper, else estimated from each run's reversal points")
    b.add_argument("--curves", help="external force-velocity curves CSV (direction, velocity, force)")
    b.add_argument("--setting", help="the curve to take from --curves")
    b.add_argument("--columns", help="column mapping, e.g. time=Timestamp,displacement_mm=Pos,force_N=-Load")
    b.add_argument("--out", required=True, help="FVC CSV to write")
    _force(b)
    b.add_argument("--json", action="store_true")
    b = fsp.add_parser("import", help="import external force-velocity curves (a manufacturer's chart, a "
                                      "dyno program's export) as an FVC")
    b.set_defaults(fvc_func=cmd_fvc_import)
    b.add_argument("curves", help="CSV with direction, velocity (in/s, m/s, mm/s) and force (lbf, N, kN)")
    b.add_argument("--setting", help="the curve to take when the file holds several")
    b.add_argument("--out", required=True, help="FVC CSV to write")
    b.add_argument("--json", action="store_true")

    p = _sub(sp, "compare", "drive the model with a measured run; metrics for the model and an FVC",
             cmd_compare)
    _common_damper(p)
    p.add_argument("--measured", required=True, help="measured run CSV")
    p.add_argument("--fvc", help="FVC CSV (gets the definition's static gas force)")
    p.add_argument("--curves", help="external force-velocity curves CSV, compared as an FVC (with --setting)")
    p.add_argument("--setting", help="the curve to take from --curves")
    p.add_argument("--columns", help="column mapping, e.g. time=Timestamp,displacement_mm=Pos,force_N=-Load")
    p.add_argument("--out", help="folder for overlay plots")

    p = _sub(sp, "road", "drive the model with a measured displacement (CSV or MAT)", cmd_road)
    _common_damper(p)
    p.add_argument("--input", required=True, help="displacement CSV or MAT")
    p.add_argument("--columns", help="column mapping")
    p.add_argument("--cutoff-hz", type=_positive, default=30.0, help="cut-off of the zero-phase velocity filter")
    p.add_argument("--out", required=True, help="output folder")
    p = _sub(sp, "calibrate", "fit definition values (default: the thesis's 10) to measured runs; intervals, "
                              "correlations, holdout metrics, calibrated TOML, report.html", cmd_calibrate)
    _common_damper(p)
    p.add_argument("--measured", nargs="+", required=True, metavar="RUN.csv", help="training runs (CSV)")
    p.add_argument("--holdout", nargs="+", metavar="RUN.csv", help="runs the fit never sees, only scored")
    p.add_argument("--holdout-set", action="append", metavar="KEY=VALUE",
                   help="definition value that differs on the holdout runs (repeatable), e.g. "
                        "gas.preload_bar_gauge=10.342")
    p.add_argument("--params", help="comma-separated key paths or thesis names to fit "
                                    "(default K1..K4,ScaleAch1..4,leakageGap,s_rel)")
    p.add_argument("--columns", help="column mapping, e.g. time=Timestamp,displacement_mm=Pos,force_N=-Load")
    p.add_argument("--sample-rate-hz", type=_positive, default=None, help="derive time from the row index")
    p.add_argument("--cutoff-hz", type=_positive, default=30.0, help="cut-off of the zero-phase velocity filter")
    p.add_argument("--settle-cycles", type=_SETTLE, default=1, help="leading whole cycles driven but not scored")
    p.add_argument("--radial-weight", type=_float_range(0.0), default=0.0, help="weight of the loop-shape (radial) residuals")
    p.add_argument("--no-delay", action="store_true", help="do not fit the force-channel time delay")
    p.add_argument("--fit-offset", action="store_true",
                   help="fit the force channel's zero offset (N, the load-cell zero; shared by all runs, "
                        "carried over to the holdout runs)")
    p.add_argument("--starts", type=_int_range(1, 1000), default=1, help="least-squares starts (nominal + Latin hypercube)")
    p.add_argument("--seed", type=_integer, default=0)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler address (default: a LocalCluster of processes; 'serial': no Dask)")
    p.add_argument("--workers", type=_int_range(1, 1024), default=None, help="worker processes of the LocalCluster")
    p.add_argument("--no-report", action="store_true", help="skip report.html and the PNGs")
    p.add_argument("--out", required=True, help="output folder: calibrated.toml, calibration.json, report.html")

    p = _sub(sp, "export-fmu", "export an FMU (Model Exchange + Co-Simulation) of a damper definition",
             cmd_export_fmu)
    _common_damper(p)
    p.add_argument("--fmi", type=_integer, choices=(2, 3), default=2, help="FMI version (2: Adams, Simulink; 3)")
    p.add_argument("--platforms", default="linux64", help="comma-separated: linux64, win64 (mingw-w64)")
    p.add_argument("--source", action="store_true", help="also ship the C sources (source FMU)")
    p.add_argument("--out", required=True, help="the .fmu file to write")
    _force(p)

    p = _sub(sp, "rig", "four-post rig: 7-DOF car (or quarter car) with co-simulated dampers; comfort and "
                        "road-holding figures, report.html", cmd_rig)
    p.add_argument("vehicle", help="vehicle definition TOML, e.g. vehicles/passenger_car.toml")
    p.add_argument("--damper", required=True, metavar="FRONT.toml,REAR.toml",
                   help="damper definitions or built-in names: one for all corners, or front,rear")
    p.add_argument("--coupling", default="native", choices=["native", "fmu", "fvc", "linear"])
    p.add_argument("--comm-step-ms", type=_positive, default=1.0, help="co-simulation communication step, ms")
    p.add_argument("--no-input-derivatives", action="store_true",
                   help="fmu coupling: hold x and v over each step (no fmi2SetRealInputDerivatives)")
    p.add_argument("--input", required=True, metavar="SPEC",
                   help="sweep | sweep:F0-F1@V_M_S | sine:AMP_MM@FREQ_HZ | iso8608:CLASS@SPEED_M_S | "
                        "crg:PATH@SPEED_M_S | rsp:PATH | csv:PATH")
    p.add_argument("--duration-s", type=_positive, default=None, help="run length for generated and CRG inputs")
    p.add_argument("--seed", type=_integer, default=0, help="random seed of iso8608 roads")
    p.add_argument("--compare", default="fvc", help="other couplings run on the same input for the report "
                                                   "(comma-separated; '' for none)")
    p.add_argument("--out", required=True, help="output folder: report.html, summary.json, PNGs")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    return ap


def _error_text(exc) -> str:
    """The one-line message for an exception a user's input caused."""
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    if isinstance(exc, MemoryError):
        return "input too large to hold in memory"
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def main(argv=None):
    """Run the command line; bad input exits 2 with ``damperlab: error: ...``, a bug exits 3.

    ``--debug`` (anywhere on the line) shows the traceback instead.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        if debug:
            raise
        _eprint("damperlab: interrupted")
        return 130
    except (DamperlabError, ValueError, RuntimeError, OSError, RecursionError, MemoryError) as exc:
        if debug:
            raise
        _eprint(f"damperlab: error: {_error_text(exc)}")
        return 2
    except Exception as exc:  # a bug: say so in one line, keep the traceback for --debug
        if debug:
            raise
        _eprint(f"damperlab: internal error: {type(exc).__name__}: {_error_text(exc)} "
                "(a bug in damperlab; rerun with --debug for the traceback)")
        return 3


if __name__ == "__main__":
    sys.exit(main())
