# SPDX-License-Identifier: Apache-2.0
"""The virtual dyno: test programs, per-run figures of merit, the dyno report.

The thesis's sine program (table 1) is data below.  Each run starts with the
damper at rest at the run's mean position, runs ``settle_cycles`` to reach the
periodic state and records ``cycles`` more.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics, signals
from . import outputs as out_files  # not `outputs`: that is the name of the kept-outputs argument
from .fvc import FVC
from .io.measured import write_run_csv
from .progress import bar as progress_bar

KINDS = ("sine", "triangle", "velocity_points", "frequency_response")
POSITIONS = ("mid", "high", "low")
DEFAULT_ROUNDING_FRACTION = 0.1


def programs_dir() -> Path:
    """Folder of the built-in programs (``damperlab/programs/*.toml``, shipped in the wheel)."""
    return Path(__file__).resolve().parent / "programs"


def builtin_programs() -> list[str]:
    """Names of the built-in programs (``table1``, ``low_speed``, ``velocity_points``, ...)."""
    return sorted(p.stem for p in programs_dir().glob("*.toml"))


@dataclass
class RunSpec:
    """One dyno run.

    ``kind`` is ``sine`` (amplitude, frequency), ``triangle`` (constant plateau
    velocity ``velocity_m_s`` between rounded reversals, ``rounding_fraction`` of
    the stroke; ``frequency_hz`` is then 1 / period) or ``frequency_response``
    (a small sine of a frequency-response sweep, ``group`` names the sweep).
    ``position`` is ``mid|high|low``; ``offset_override_mm`` sets the mean
    position instead; ``temperature_degC`` sets the definition's oil temperature
    for this run (None: the definition's own).
    """

    number: int
    amplitude_mm: float
    frequency_hz: float
    position: str = "mid"
    offset_override_mm: float | None = None
    kind: str = "sine"
    velocity_m_s: float | None = None
    rounding_fraction: float = DEFAULT_ROUNDING_FRACTION
    temperature_degC: float | None = None
    group: str | None = None

    @property
    def name(self) -> str:
        pos = "" if self.position == "mid" else f"_{self.position}"
        if self.offset_override_mm is not None and self.offset_override_mm != 0:
            pos += f"_off{self.offset_override_mm:+g}mm"
        temp = "" if self.temperature_degC is None else f"_{self.temperature_degC:g}degC"
        if self.kind == "triangle":
            body = f"tri{self.amplitude_mm:g}mm@{self.velocity_m_s * 1e3:g}mm_s"
        elif self.kind == "frequency_response":
            body = f"fr{self.amplitude_mm:g}mm@{self.frequency_hz:.4g}Hz"
        else:
            body = f"{self.amplitude_mm:g}mm@{self.frequency_hz:.4g}Hz"
        return f"run{self.number:02d}_{body}{pos}{temp}"

    @property
    def peak_velocity_m_s(self) -> float:
        """Nominal peak speed: ``2 pi f A`` (sine), the plateau speed (triangle)."""
        if self.kind == "triangle":
            return float(self.velocity_m_s)
        return 2 * math.pi * self.frequency_hz * self.amplitude_mm * 1e-3

    def offset_mm(self, stroke_mm: float, margin_mm: float) -> float:
        """Mean position: 0 at mid; high/low sit ``margin_mm`` short of the end stop."""
        if self.offset_override_mm is not None:
            if abs(self.offset_override_mm) + self.amplitude_mm > stroke_mm / 2:
                raise ValueError(
                    f"offset {self.offset_override_mm} mm with amplitude {self.amplitude_mm} mm "
                    f"leaves the stroke (+-{stroke_mm / 2} mm)"
                )
            return float(self.offset_override_mm)
        if self.position == "mid":
            return 0.0
        room = stroke_mm / 2 - self.amplitude_mm - margin_mm
        if room < 0:
            raise ValueError(
                f"{self.name}: amplitude {self.amplitude_mm} mm does not fit the stroke "
                f"{stroke_mm} mm with a {margin_mm} mm margin"
            )
        return room if self.position == "high" else -room


def fit_to_stroke(specs, stroke_mm: float, margin_mm: float = 5.0, say=None) -> list[RunSpec]:
    """The runs of a program that a damper's stroke can take, shortened or skipped where needed.

    A mid-position run whose amplitude exceeds ``stroke/2 - margin`` is run at that
    amplitude instead (a shorter stroke at the same frequency); a ``high``/``low`` run
    or one with a fixed offset that does not fit is skipped.  Each change is said
    through ``say`` (default: a :class:`UserWarning`), naming the run and why.
    """
    import warnings

    say = say or (lambda msg: warnings.warn(msg, UserWarning, stacklevel=3))
    half = stroke_mm / 2
    out = []
    for s in specs:
        if s.position == "mid" and s.offset_override_mm is None:
            room = half - margin_mm
            if s.amplitude_mm > room:
                if room <= 0:
                    say(
                        f"{s.name}: skipped, the stroke ({stroke_mm:g} mm) leaves no room with a {margin_mm:g} mm "
                        "margin"
                    )
                    continue
                say(
                    f"{s.name}: amplitude {s.amplitude_mm:g} mm shortened to {room:g} mm to fit the stroke "
                    f"({stroke_mm:g} mm, {margin_mm:g} mm margin at each end)"
                )
                f = (
                    1.0 / signals.rounded_triangle_period_s(room, s.velocity_m_s, s.rounding_fraction)
                    if s.kind == "triangle"
                    else s.frequency_hz
                )  # a triangle keeps its plateau speed
                s = dataclasses.replace(s, amplitude_mm=room, frequency_hz=f)
            out.append(s)
            continue
        try:
            s.offset_mm(stroke_mm, margin_mm)
        except ValueError as exc:
            say(f"{s.name}: skipped, {str(exc).split(': ', 1)[-1]}")
            continue
        out.append(s)
    return out


@dataclass
class Program:
    """A dyno program: its name, the file it came from and its runs (expanded)."""

    name: str
    runs: list
    file: str = ""


# ------------------------------------------------------------ program files
_RUN_KEYS = {
    "sine": {"amplitude_mm", "frequency_hz", "peak_velocity_m_s"},
    "triangle": {"amplitude_mm", "velocity_m_s", "rounding_fraction"},
    "velocity_points": {"amplitude_mm", "velocities_m_s"},
    "frequency_response": {"amplitude_mm", "frequencies_hz", "frequency_start_hz", "frequency_end_hz", "count"},
}
_COMMON_KEYS = {"kind", "offset_mm", "position", "temperature_degC", "name"}
#: Oil temperatures a run may set, degC (the definition's own range for oil.temperature_degC).
TEMPERATURE_RANGE_DEGC = (-40.0, 150.0)


def _num(file, key, v, lo=None, hi=None, lo_open=True, why=""):
    """A finite number within bounds, or DefinitionError(file, key, value, why)."""
    from .errors import DefinitionError

    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise DefinitionError(file, key, v, "must be a finite number" + (f" ({why})" if why else ""))
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise DefinitionError(file, key, v, f"must be {'>' if lo_open else '>='} {lo:g}" + (f" ({why})" if why else ""))
    if hi is not None and v > hi:
        raise DefinitionError(file, key, v, f"must be <= {hi:g}" + (f" ({why})" if why else ""))
    return float(v)


def _num_list(file, key, v, lo=0.0, hi=None, why=""):
    from .errors import DefinitionError

    if not isinstance(v, list) or not v:
        raise DefinitionError(file, key, v, "must be a non-empty list of numbers")
    return [_num(file, f"{key}[{i}]", x, lo, hi, why=why) for i, x in enumerate(v)]


def parse_program(data: dict, file: str = "<dict>") -> Program:
    """Validate a program table (as read from TOML) and expand it into runs.

    Every problem raises :class:`~damperlab.errors.DefinitionError` naming the
    file, the key (``runs[2].frequency_hz``), the value and why.  The rules:

    - ``[program] name`` (a string; default: the file name) and a non-empty
      ``[[runs]]`` list;
    - each run has ``kind`` (``sine``, ``triangle``, ``velocity_points``,
      ``frequency_response``), ``amplitude_mm > 0`` and only the keys of its kind
      plus ``offset_mm``, ``position`` (``mid|high|low``) and
      ``temperature_degC`` (-40..150);
    - ``sine``: exactly one of ``frequency_hz`` and ``peak_velocity_m_s``
      (then ``f = v / (2 pi A)``);
    - ``triangle``: ``velocity_m_s`` and optional ``rounding_fraction``
      (0 < r < 1, default 0.1);
    - ``velocity_points``: ``velocities_m_s``, one sine per point at
      ``f = v / (2 pi A)``;
    - ``frequency_response``: ``frequencies_hz`` or ``frequency_start_hz``,
      ``frequency_end_hz`` and ``count`` (log-spaced, ends included);
    - every run's peak speed is at most 10 m/s.
    """
    from .errors import DefinitionError

    if not isinstance(data, dict):
        raise DefinitionError(file, "<file>", type(data).__name__, "a program is a TOML table")
    unknown = sorted(set(data) - {"program", "runs"})
    if unknown:
        raise DefinitionError(file, unknown[0], data[unknown[0]], "unknown table; a program has [program] and [[runs]]")
    head = data.get("program", {})
    if not isinstance(head, dict):
        raise DefinitionError(file, "program", head, "must be a table ([program] name = ...)")
    bad = sorted(set(head) - {"name", "description"})
    if bad:
        raise DefinitionError(
            file, f"program.{bad[0]}", head[bad[0]], "unknown key; [program] has name and description"
        )
    name = head.get("name", Path(file).stem)
    if not isinstance(name, str) or not name.strip():
        raise DefinitionError(file, "program.name", name, "must be a non-empty string")
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise DefinitionError(file, "runs", runs, "a program lists its runs as [[runs]] tables")
    specs = []
    for k, r in enumerate(runs):
        key = f"runs[{k}]"
        if not isinstance(r, dict):
            raise DefinitionError(file, key, r, "each run is a table")
        kind = r.get("kind")
        if kind not in KINDS:
            raise DefinitionError(file, key + ".kind", kind, "must be one of " + ", ".join(KINDS))
        extra = sorted(set(r) - _RUN_KEYS[kind] - _COMMON_KEYS)
        if extra:
            raise DefinitionError(
                file,
                f"{key}.{extra[0]}",
                r[extra[0]],
                f"not a key of a {kind} run; allowed: " + ", ".join(sorted(_RUN_KEYS[kind] | _COMMON_KEYS - {"name"})),
            )
        if "amplitude_mm" not in r:
            raise DefinitionError(file, key + ".amplitude_mm", None, "every run needs an amplitude (mm)")
        amp = _num(file, key + ".amplitude_mm", r["amplitude_mm"], 0.0)
        pos = r.get("position", "mid")
        if pos not in POSITIONS:
            raise DefinitionError(file, key + ".position", pos, "must be mid, high or low")
        off = r.get("offset_mm")
        if off is not None:
            off = _num(file, key + ".offset_mm", off)
            if pos != "mid":
                raise DefinitionError(file, key + ".offset_mm", off, "give either offset_mm or position, not both")
        temp = r.get("temperature_degC")
        if temp is not None:
            temp = _num(
                file,
                key + ".temperature_degC",
                temp,
                TEMPERATURE_RANGE_DEGC[0],
                TEMPERATURE_RANGE_DEGC[1],
                lo_open=False,
                why="the oil's range",
            )
        common = dict(position=pos, offset_override_mm=off, temperature_degC=temp)

        def vmax(kk, v_pk, f=None):
            if v_pk > MAX_PEAK_VELOCITY_M_S:
                raise DefinitionError(
                    file,
                    kk,
                    f if f is not None else v_pk,
                    f"peak velocity {v_pk:.3g} m/s is above {MAX_PEAK_VELOCITY_M_S:g} m/s "
                    "(beyond any dyno and the valve data)",
                )

        n0 = len(specs)
        if kind == "sine":
            has_f, has_v = "frequency_hz" in r, "peak_velocity_m_s" in r
            if has_f == has_v:
                raise DefinitionError(
                    file,
                    key + ".frequency_hz",
                    r.get("frequency_hz"),
                    "a sine run gives exactly one of frequency_hz and peak_velocity_m_s",
                )
            if has_f:
                f = _num(file, key + ".frequency_hz", r["frequency_hz"], 0.0)
                vmax(key + ".frequency_hz", 2 * math.pi * f * amp * 1e-3, f)
            else:
                v = _num(file, key + ".peak_velocity_m_s", r["peak_velocity_m_s"], 0.0)
                vmax(key + ".peak_velocity_m_s", v)
                f = v / (2 * math.pi * amp * 1e-3)
            specs.append(RunSpec(n0 + 1, amp, f, **common))
        elif kind == "triangle":
            if "velocity_m_s" not in r:
                raise DefinitionError(
                    file, key + ".velocity_m_s", None, "a triangle run needs its plateau velocity (m/s)"
                )
            v = _num(file, key + ".velocity_m_s", r["velocity_m_s"], 0.0)
            vmax(key + ".velocity_m_s", v)
            rf = _num(
                file,
                key + ".rounding_fraction",
                r.get("rounding_fraction", DEFAULT_ROUNDING_FRACTION),
                0.0,
                why="the fraction of the stroke the two reversals take, 0 < r < 1",
            )
            if rf >= 1:
                raise DefinitionError(
                    file,
                    key + ".rounding_fraction",
                    rf,
                    "must be below 1 (the fraction of the stroke the two reversals take)",
                )
            T = signals.rounded_triangle_period_s(amp, v, rf)
            specs.append(RunSpec(n0 + 1, amp, 1.0 / T, kind="triangle", velocity_m_s=v, rounding_fraction=rf, **common))
        elif kind == "velocity_points":
            if "velocities_m_s" not in r:
                raise DefinitionError(file, key + ".velocities_m_s", None, "list the peak velocities (m/s)")
            vs = _num_list(file, key + ".velocities_m_s", r["velocities_m_s"])
            for i, v in enumerate(vs):
                vmax(f"{key}.velocities_m_s[{i}]", v)
                specs.append(RunSpec(len(specs) + 1, amp, v / (2 * math.pi * amp * 1e-3), **common))
        else:
            if "frequencies_hz" in r:
                if any(kk in r for kk in ("frequency_start_hz", "frequency_end_hz", "count")):
                    raise DefinitionError(
                        file,
                        key + ".frequencies_hz",
                        r["frequencies_hz"],
                        "give frequencies_hz or a range (frequency_start_hz, frequency_end_hz, count), not both",
                    )
                fs = _num_list(file, key + ".frequencies_hz", r["frequencies_hz"])
            else:
                for kk in ("frequency_start_hz", "frequency_end_hz", "count"):
                    if kk not in r:
                        raise DefinitionError(
                            file,
                            f"{key}.{kk}",
                            None,
                            "a frequency_response run gives "
                            "frequencies_hz, or frequency_start_hz, frequency_end_hz and count",
                        )
                f0 = _num(file, key + ".frequency_start_hz", r["frequency_start_hz"], 0.0)
                f1 = _num(file, key + ".frequency_end_hz", r["frequency_end_hz"], 0.0)
                if f1 <= f0:
                    raise DefinitionError(file, key + ".frequency_end_hz", f1, "must be above frequency_start_hz")
                cnt = r["count"]
                if isinstance(cnt, bool) or not isinstance(cnt, int) or not 2 <= cnt <= 200:
                    raise DefinitionError(file, key + ".count", cnt, "must be an integer in [2, 200]")
                fs = [float(x) for x in np.geomspace(f0, f1, cnt)]
            group = f"fr{k}"
            for i, f in enumerate(fs):
                vmax(f"{key}.frequencies_hz[{i}]", 2 * math.pi * f * amp * 1e-3, f)
                specs.append(RunSpec(len(specs) + 1, amp, f, kind="frequency_response", group=group, **common))
    return Program(name.strip(), specs, file)


def load_program(path_or_name) -> Program:
    """A program from a TOML file, or a built-in by name (:func:`builtin_programs`)."""
    from .errors import DefinitionError

    if isinstance(path_or_name, Program):
        return path_or_name
    p = Path(str(path_or_name))
    if not p.is_file():
        if p.suffix == "" and not p.parent.parts:
            q = programs_dir() / f"{p.name}.toml"
            if not q.is_file():
                raise DefinitionError(
                    str(p),
                    "<file>",
                    str(path_or_name),
                    "no such file and no built-in program of that name; built-in: " + ", ".join(builtin_programs()),
                )
            p = q
        else:
            raise DefinitionError(str(p), "<file>", None, "no such program file")
    st = p.stat()
    prog = _parsed_program(str(p), st.st_mtime_ns, st.st_size)
    # a copy: the caller may change its runs, the cache keeps the file's
    return Program(prog.name, [dataclasses.replace(r) for r in prog.runs], prog.file)


@functools.lru_cache(maxsize=32)
def _parsed_program(path: str, mtime_ns: int, size: int) -> Program:
    """The program file at ``path``, parsed once per version of the file (its
    modification time and size are part of the key, so an edited file is read again)."""
    import tomllib

    from .definition import read_text
    from .errors import DefinitionError

    try:
        data = tomllib.loads(read_text(Path(path)))
    except tomllib.TOMLDecodeError as e:
        raise DefinitionError(path, "<file>", None, f"not valid TOML: {e}") from None
    return parse_program(data, path)


def program(name="table1") -> list[RunSpec]:
    """The runs of a program: a built-in name (``table1``: thesis table 1, 16 runs) or a file."""
    return load_program(name).runs


@dataclass
class RunResult:
    """A simulated run: its spec, the recorded cycles and its figures of merit."""

    spec: RunSpec
    offset_mm: float
    result: object  # model.Result of the whole run
    rec: slice  # recorded samples
    summary: dict = field(default_factory=dict)

    @property
    def t(self):
        return self.result.t[self.rec]

    @property
    def x(self):
        return self.result.x[self.rec]

    @property
    def v(self):
        return self.result.v[self.rec]

    @property
    def F(self):
        return self.result.F[self.rec]

    @property
    def name(self):
        return self.spec.name


MIN_SAMPLES_PER_CYCLE = 20  # fewer cannot resolve the peak or the loop area of a sine
MAX_PEAK_VELOCITY_M_S = 10.0  # beyond any dyno, and beyond the valve data
#: Output samples of one run at most: 20 M samples hold about 3.4 GB with every output of a
#: three-node damper (169 bytes a sample), the most a run should ask of a workstation.
MAX_RUN_SAMPLES = 20_000_000


def check_run_options(spec, settle_cycles, cycles, samples_per_cycle):
    """Refuse run options without physical meaning (ValueError naming the option).

    ``cycles >= 1`` (a figure of merit needs a recorded cycle), ``settle_cycles >= 0``,
    ``samples_per_cycle >= 20``, ``(settle_cycles + cycles) samples_per_cycle <=``
    :data:`MAX_RUN_SAMPLES` (the outputs' memory), amplitude and frequency finite and > 0,
    and a peak velocity ``2 pi f A <= 10 m/s``.
    """
    for name, v, lo in (
        ("cycles", cycles, 1),
        ("settle_cycles", settle_cycles, 0),
        ("samples_per_cycle", samples_per_cycle, MIN_SAMPLES_PER_CYCLE),
    ):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    n = (settle_cycles + cycles) * samples_per_cycle
    if n > MAX_RUN_SAMPLES:
        raise ValueError(
            f"{spec.name}: (settle_cycles + cycles) x samples_per_cycle = {n} output samples, "
            f"above {MAX_RUN_SAMPLES}: use fewer cycles or fewer samples per cycle"
        )
    for name, v in (("amplitude_mm", spec.amplitude_mm), ("frequency_hz", spec.frequency_hz)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{spec.name}: {name} must be a finite number > 0, got {v!r}")
    v_pk = spec.peak_velocity_m_s
    if not math.isfinite(v_pk) or v_pk > MAX_PEAK_VELOCITY_M_S:
        raise ValueError(f"{spec.name}: peak velocity {v_pk:.3g} m/s is above {MAX_PEAK_VELOCITY_M_S:g} m/s")


#: The outputs per sample that a run's summary (:func:`run_sine`) and the FVC need: the
#: force, the dissipated energy, the oil mass (its drift) and the cavitation flag.  A run
#: that keeps only these stores 25 bytes a sample instead of all the outputs (169 for
#: damper B), which is most of the cost of a long run at 200 samples a cycle.
SUMMARY_OUTPUTS = ("F", "E_diss", "oil_mass", "cavitation")


def run_sine(
    damper,
    spec: RunSpec,
    settle_cycles=3,
    cycles=5,
    samples_per_cycle=200,
    margin_mm=5.0,
    rtol=None,
    atol_bar=None,
    outputs=None,
) -> RunResult:
    """Simulate one run (sine, triangle or frequency-response sine) and compute its figures of merit.

    Parameters
    ----------
    damper : damperlab.Damper
    spec : RunSpec
    settle_cycles, cycles : int
        Cycles run before recording, and recorded cycles.
    samples_per_cycle : int
        Output samples per period (the integrator lands on each).
    margin_mm : float
        Distance kept from the end stop for the ``high``/``low`` positions.
    outputs : sequence of str, optional
        The outputs kept per sample (:meth:`damperlab.Damper.simulate`); default
        all.  :data:`SUMMARY_OUTPUTS` is the least the summary needs.

    Returns
    -------
    RunResult
        ``summary`` has ``peak_force_rebound_N``, ``peak_force_compression_N``,
        ``peak_velocity_m_s``, ``gas_force_N`` (at rest at the mean position),
        ``min_pressure_bar``, ``cavitation``, ``oil_mass_drift_rel``,
        ``loop_work_J`` (the loop integral of F dx over the recorded cycles),
        ``dissipated_J``, ``energy_balance_rel_error`` and ``wall_time_s``;
        a triangle run adds ``plateau_force_rebound_N`` and
        ``plateau_force_compression_N`` (the mean force over the samples at the
        plateau speed, see :func:`plateau_forces`), a frequency-response run
        ``dynamic_stiffness_N_per_mm`` and ``loss_angle_deg`` of its last cycle
        (:func:`fundamental_stiffness`).
    """
    check_run_options(spec, settle_cycles, cycles, samples_per_cycle)
    stroke = damper.definition.data["geometry"]["stroke_mm"]
    off = spec.offset_mm(stroke, margin_mm)
    total = settle_cycles + cycles
    if spec.kind == "triangle":
        sig = signals.rounded_triangle(
            spec.amplitude_mm,
            spec.velocity_m_s,
            total,
            offset_mm=off,
            samples_per_cycle=samples_per_cycle,
            rounding_fraction=spec.rounding_fraction,
            name=spec.name,
        )
    else:
        sig = signals.sine(
            spec.amplitude_mm,
            spec.frequency_hz,
            total,
            offset_mm=off,
            samples_per_cycle=samples_per_cycle,
            name=spec.name,
        )
    t0 = time.perf_counter()
    keep = None if outputs is None else tuple(dict.fromkeys((*SUMMARY_OUTPUTS, *outputs)))
    res = damper.simulate(sig.t, sig.x, sig.v, rtol=rtol, atol_bar=atol_bar, name=spec.name, outputs=keep)
    wall = time.perf_counter() - t0
    k0 = settle_cycles * samples_per_cycle
    rec = slice(k0, None)
    run = RunResult(spec, off, res, rec)
    W = metrics.loop_area(run.x, run.F, close=False)
    E = float(res.E_diss[-1] - res.E_diss[k0])
    run.summary = {
        "name": spec.name,
        "kind": spec.kind,
        "amplitude_mm": spec.amplitude_mm,
        "frequency_hz": spec.frequency_hz,
        "offset_mm": off,
        "position": spec.position,
        "peak_force_rebound_N": float(run.F.max()),
        "peak_force_compression_N": float(run.F.min()),
        "peak_velocity_m_s": float(np.abs(run.v).max()),
        "gas_force_N": float(damper.gas_force(off * 1e-3)),
        "min_pressure_bar": float(res.p_min / 1e5),
        "cavitation": bool(res.cavitation.any()),
        "oil_mass_drift_rel": res.oil_mass_drift_rel,
        "loop_work_J": float(W),
        "dissipated_J": E,
        "energy_balance_rel_error": float((W - E) / E) if E > 0 else float("nan"),
        "steps": int(res.stats["n_steps"]),
        "samples_per_cycle": int(samples_per_cycle),
        "wall_time_s": wall,
        "simulated_s": float(sig.t[-1]),
        "temperature_degC": float(damper.definition.data["oil"]["temperature_degC"]),
    }
    if spec.kind == "triangle":
        run.summary["velocity_m_s"] = spec.velocity_m_s
        run.summary["rounding_fraction"] = spec.rounding_fraction
        run.summary.update(plateau_forces(run.v, run.F, spec.velocity_m_s))
    if spec.kind == "frequency_response":
        run.summary["group"] = spec.group
        last = slice(-(samples_per_cycle + 1), -1)  # one settled period, N equally spaced samples
        run.summary.update(fundamental_stiffness(run.t[last], run.x[last], run.F[last], spec.frequency_hz))
    return run


def plateau_forces(v, F, velocity_m_s, rel_tol=1e-9) -> dict:
    """Mean force over the samples at the plateau speed of a triangle run, N.

    The samples with ``|v - V| <= rel_tol V`` (rebound) and ``|v + V| <= rel_tol V``
    (compression): the constant-velocity force, the force-velocity point a
    triangle run measures directly.
    """
    V = float(velocity_m_s)
    reb = np.abs(v - V) <= rel_tol * V
    com = np.abs(v + V) <= rel_tol * V
    if not (reb.any() and com.any()):
        raise ValueError("the run has no samples at its plateau speed in both directions")
    return {
        "plateau_force_rebound_N": float(F[reb].mean()),
        "plateau_force_compression_N": float(F[com].mean()),
        "plateau_samples": int(reb.sum() + com.sum()),
    }


def fundamental_stiffness(t, x, F, frequency_hz) -> dict:
    r"""Dynamic stiffness and loss angle at the fundamental of one period.

    Least-squares fit of ``y = c_0 + a \cos\omega t + b \sin\omega t`` to the
    displacement and to the force (for ``N`` equally spaced samples over one
    period this is the first DFT coefficient), phasors ``Y = a - i b``, and

    .. math::

        K = \frac{\hat F}{\hat x}, \qquad |K| \;(\mathrm{N/mm}), \qquad
        \delta = \arg K \;(\mathrm{deg}).

    A spring ``F = k x`` gives ``delta = 0``; a dashpot ``F = c v`` gives
    ``|K| = c omega`` and ``delta = 90``; a spring and dashpot in parallel
    ``|K| = sqrt(k^2 + (c omega)^2)``, ``tan delta = c omega / k``.  A table
    force ``F(v)`` driven by a sine is even in ``omega t`` about the velocity
    peak, so its fundamental is in phase with ``v``: 90 degrees at every frequency.

    Returns
    -------
    dict
        ``dynamic_stiffness_N_per_mm``, ``loss_angle_deg``, ``storage_stiffness_N_per_mm``
        (``Re K``), ``loss_stiffness_N_per_mm`` (``Im K``).
    """
    w = 2 * math.pi * float(frequency_hz)
    t = np.asarray(t, float)
    M = np.column_stack((np.ones_like(t), np.cos(w * t), np.sin(w * t)))
    cx = np.linalg.lstsq(M, np.asarray(x, float), rcond=None)[0]
    cf = np.linalg.lstsq(M, np.asarray(F, float), rcond=None)[0]
    X = complex(cx[1], -cx[2])
    Fh = complex(cf[1], -cf[2])
    K = Fh / X / 1e3  # N/mm
    return {
        "dynamic_stiffness_N_per_mm": float(abs(K)),
        "loss_angle_deg": float(np.degrees(np.angle(K))),
        "storage_stiffness_N_per_mm": float(K.real),
        "loss_stiffness_N_per_mm": float(K.imag),
    }


@dataclass
class DynoResult:
    """All runs of a program, the FVC built from them, and where files went."""

    damper_name: str
    runs: list
    fvc: FVC
    out_dir: Path | None = None
    report: Path | None = None
    wall_time_s: float = 0.0
    program: str = "table1"
    frequency_response: list = field(default_factory=list)

    def summary(self) -> dict:
        return {
            "damper": self.damper_name,
            "program": self.program,
            "runs": [r.summary for r in self.runs],
            "frequency_response": self.frequency_response,
            "report": str(self.report) if self.report else None,
            "wall_time_s": self.wall_time_s,
        }


def fvc_from_runs(runs, gas_force_N: float) -> FVC:
    """FVC by the peak-velocity method from the recorded cycles of mid-position runs.

    The sine runs at mid position (not those of a frequency-response sweep)
    make the table; a program without such runs uses all its mid-position runs.
    """
    mids = [r for r in runs if r.spec.position == "mid" and r.spec.offset_override_mm in (None, 0)]
    sines = [r for r in mids if r.spec.kind == "sine"]
    mids = sines or mids
    if not mids:
        raise ValueError("the program has no mid-position run to build the FVC from")
    fv = FVC.from_peak_velocity(
        [
            {
                "name": r.name,
                "t": r.t,
                "x": r.x,
                "v": r.v,
                "F": r.F,
                "gas_force_N": r.summary.get("gas_force_N", gas_force_N),
            }
            for r in mids
        ],
        gas_force_N=gas_force_N,
    )
    fv.meta["gas_force_source"] = "model gas_force() at each run's mean position (dyno summary gas_force_N)"
    return fv


def frequency_response(runs, fvc) -> list:
    """Dynamic stiffness and loss angle against frequency, the model and its FVC side by side.

    For each frequency-response sweep (runs sharing ``spec.group``), each run's
    last recorded period gives the model's values (:func:`fundamental_stiffness`)
    and the FVC's, from the table force on the same displacement.
    """
    groups = {}
    for r in runs:
        if r.spec.kind == "frequency_response":
            groups.setdefault(r.spec.group, []).append(r)
    out = []
    for g, rs in groups.items():
        rs = sorted(rs, key=lambda r: r.spec.frequency_hz)
        model, table = [], []
        for r in rs:
            last = slice(-(r.summary["samples_per_cycle"] + 1), -1)
            model.append(fundamental_stiffness(r.t[last], r.x[last], r.F[last], r.spec.frequency_hz))
            table.append(fundamental_stiffness(r.t[last], r.x[last], fvc.force(r.v[last]), r.spec.frequency_hz))
        out.append(
            {
                "group": g,
                "amplitude_mm": rs[0].spec.amplitude_mm,
                "offset_mm": rs[0].offset_mm,
                "temperature_degC": rs[0].summary["temperature_degC"],
                "frequency_hz": [r.spec.frequency_hz for r in rs],
                "model": {k: [m[k] for m in model] for k in ("dynamic_stiffness_N_per_mm", "loss_angle_deg")},
                "fvc": {k: [m[k] for m in table] for k in ("dynamic_stiffness_N_per_mm", "loss_angle_deg")},
            }
        )
    return out


def run(
    damper,
    program_name="table1",
    out_dir=None,
    settle_cycles=3,
    cycles=5,
    samples_per_cycle=200,
    margin_mm=5.0,
    plots=True,
    progress=True,
    rtol=None,
    atol_bar=None,
    force=False,
    outputs=None,
) -> DynoResult:
    """Run a test program on a damper; optionally write CSVs, loop plots and a report.

    Parameters
    ----------
    damper : damperlab.Damper
    program_name : str, path or Program
        A built-in program (``table1``: the thesis's 16 sine runs; ``low_speed``,
        ``velocity_points``, ``frequency_response``: :func:`builtin_programs`)
        or a program TOML file (:func:`parse_program`).
    out_dir : str or Path, optional
        Where to write ``<run>.csv``, loop PNGs, ``summary.json`` and ``report.html``.
    settle_cycles, cycles, samples_per_cycle, margin_mm
        See :func:`run_sine`.
    plots : bool
        Draw the figures (only with ``out_dir``).
    progress : bool
        A progress bar of the runs (count, ETA) on stderr when it is a terminal.
    force : bool
        Write into an ``out_dir`` that holds files damperlab did not write
        (they are kept; see :mod:`damperlab.outputs`).
    outputs : sequence of str, optional
        The outputs kept per sample of every run (see :func:`run_sine`); default
        all, which ``out_dir`` needs (the CSVs hold the pressures).

    Returns
    -------
    DynoResult
        With a program that has ``frequency_response`` runs,
        :attr:`DynoResult.frequency_response` holds the model's and the FVC's
        dynamic stiffness and loss angle (:func:`frequency_response`).

    Examples
    --------
    >>> from damperlab import Damper, dyno
    >>> res = dyno.run(Damper.load("damper_a"), progress=False)
    >>> len(res.runs)
    16
    """
    prog = load_program(program_name)
    specs = fit_to_stroke(prog.runs, damper.definition.data["geometry"]["stroke_mm"], margin_mm)
    if out_dir is not None:
        out_files.check_folder(out_dir, "dyno", force)  # refuse before the runs, not after
    for spec in specs:  # refuse a bad run before any is simulated
        check_run_options(spec, settle_cycles, cycles, samples_per_cycle)
    at = {None: damper}
    for spec in specs:
        if spec.temperature_degC not in at:
            at[spec.temperature_degC] = damper.with_overrides({"oil.temperature_degC": float(spec.temperature_degC)})
    for d in at.values():
        d.compile()  # shim stacks are solved once, before the runs are timed
    t0 = time.perf_counter()
    runs = []
    with progress_bar(len(specs), "dyno", unit="run", enabled=progress) as bar:
        for spec in specs:
            bar.set_postfix_str(spec.name)
            runs.append(
                run_sine(
                    at[spec.temperature_degC],
                    spec,
                    settle_cycles,
                    cycles,
                    samples_per_cycle,
                    margin_mm,
                    rtol=rtol,
                    atol_bar=atol_bar,
                    outputs=None if out_dir is not None else outputs,
                )
            )
            bar.update(1)
    fvc = fvc_from_runs(runs, damper.gas_force(0.0))
    for r in runs:
        F_fvc = fvc.force(r.v)
        r.summary["fvc_vs_model"] = metrics.compare(r.x, F_fvc, r.x, r.F)
    res = DynoResult(
        damper.name,
        runs,
        fvc,
        wall_time_s=time.perf_counter() - t0,
        program=prog.name,
        frequency_response=frequency_response(runs, fvc),
    )
    if out_dir is not None:
        write(res, damper, Path(out_dir), plots=plots, force=force)
    return res


def fvc_from_program(
    damper, program_name="velocity_points", settle_cycles=3, cycles=5, samples_per_cycle=200, progress=False
) -> FVC:
    """The model's own F-v table by the peak-velocity method over a program's runs.

    Each run's gas force (the model's :meth:`~damperlab.Damper.gas_force` at its
    mean position, at that run's temperature) is removed; ``fvc build --damper
    FILE --program P`` calls this.
    """
    res = run(
        damper,
        program_name,
        settle_cycles=settle_cycles,
        cycles=cycles,
        samples_per_cycle=samples_per_cycle,
        progress=progress,
        outputs=SUMMARY_OUTPUTS,
    )
    fv = res.fvc
    fv.meta["program"] = res.program
    fv.meta["damper"] = damper.name
    return fv


def run_variants(dampers, program_name="table1", out_dir=None, plots=True, force=False, **kw) -> list:
    """Run one program on several design variants and overlay them in one report.

    Each damper runs as in :func:`run` (``**kw``: its options).  With
    ``out_dir``, each variant's files carry the prefix ``v<k>_<name>_``
    (``v1_damper_a_report.html``, ...), and ``report.html`` overlays the variants'
    peak curves, FVCs and frequency responses; ``summary.json`` is
    ``{"variants": [each variant's summary]}``.

    Returns
    -------
    list of DynoResult
        In the order of ``dampers``.
    """
    if out_dir is not None:
        out_files.check_folder(out_dir, "dyno", force)
        kw["outputs"] = None  # the files hold every output, as run() keeps them with out_dir
    results = [run(d, program_name, out_dir=None, plots=False, **kw) for d in dampers]
    if out_dir is not None:
        out = Path(out_dir)
        with out_files.OutputFolder(out, "dyno", force=force) as of:
            for k, (res, d) in enumerate(zip(results, dampers), 1):
                _write_staged(res, d, out, of.stage, plots, prefix=variant_prefix(k, d.name))
            figures = {}
            if plots:
                from .report.plot import loops

                figures = loops.variant_figures(results, of.stage)
            from . import report

            report.variants_report(results, dampers, figures, of.stage / "report.html")
            (of.stage / "summary.json").write_text(
                json.dumps({"variants": [r.summary() for r in results]}, indent=2, default=_jsonable)
            )
        for res in results:
            res.out_dir = out
    return results


def variant_prefix(k: int, name: str) -> str:
    """File-name prefix of variant ``k`` (1-based): ``v<k>_<name>_`` with unsafe characters as ``_``."""
    import re

    return f"v{k}_" + re.sub(r"[^A-Za-z0-9._-]+", "_", name)[:40] + "_"


def _jsonable(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write(res: DynoResult, damper, out: Path, plots=True, force=False):
    """Write run CSVs, figures, ``summary.json``, ``fvc.csv`` and ``report.html``.

    The files are staged and moved in together (:class:`damperlab.outputs.OutputFolder`):
    a previous dyno run in ``out`` is replaced whole, its stale files removed.
    """
    out = Path(out)
    with out_files.OutputFolder(out, "dyno", force=force) as of:
        _write_staged(res, damper, out, of.stage, plots)
    return res


class _Figures:
    """The dyno's PNG figures (:func:`damperlab.report.plot.loops.dyno_figures`), drawn in a
    forked process while the caller writes the HTML report, or in this one.

    The PNGs and the report's interactive figures take about the same time (4.8 s and
    3.4 s for the table-1 program), so on two cores the pair takes the longer of the
    two.  Without ``fork`` (Windows, macOS's default), on one core, in a daemonic process or
    beside other threads the PNGs are drawn here, first.  A failure in the child is raised here with its message.

    Use as a context manager: ``names`` (the figures' names, all the report needs)
    inside, the PNGs written when it exits.
    """

    def __init__(self, res, stage: Path, prefix: str, plots: bool):
        self.res, self.stage, self.prefix, self.plots = res, stage, prefix, plots
        self.names: dict = {}
        self._proc = self._conn = None

    def __enter__(self):
        if not self.plots:
            return self
        import multiprocessing as mp
        import os
        import sys
        import threading

        # the names as dyno_figures makes them, without importing matplotlib here (__exit__
        # checks them against the child's)
        r = self.res
        self.names = dict.fromkeys(
            [x.name for x in r.runs] + ["peak_curve"] + (["frequency_response"] if r.frequency_response else []), True
        )
        # drawn here without fork, on one core, in a daemonic process (a Dask worker's or a
        # pool's: it may not have children), or beside other threads (a notebook kernel's:
        # a forked child would find their locks held)
        if (
            "fork" not in mp.get_all_start_methods()
            or (os.cpu_count() or 1) < 2
            or mp.current_process().daemon
            or threading.active_count() > 1
        ):
            from .report.plot import loops

            self.names = loops.dyno_figures(self.res, self.stage, prefix=self.prefix)
            return self
        sys.stdout.flush()  # the child must not write out the parent's pending output again
        sys.stderr.flush()
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_draw_figures, args=(self.res, self.stage, self.prefix, child), daemon=True)
        self._proc.start()
        child.close()
        return self

    def __exit__(self, exc_type, exc, tb):
        if self._proc is None:
            return False
        if exc_type is not None:  # the report failed: its figures are not wanted
            self._proc.terminate()
            self._proc.join(10)
            self._conn.close()
            return False
        try:
            msg = self._conn.recv() if self._conn.poll(600) else ("error", "no answer in 600 s")
        except EOFError:
            msg = ("error", "the process drawing them ended without an answer")
        self._proc.join(60)
        self._conn.close()
        if msg[0] == "error":
            raise RuntimeError(f"dyno: drawing the figures failed: {msg[1]}")
        if set(msg[1]) != set(self.names):  # the report named figures that were not drawn
            raise RuntimeError(f"dyno: figures drawn {sorted(msg[1])}, the report expected {sorted(self.names)}")
        return False


def _draw_figures(res, stage, prefix, conn):
    """The forked child of :class:`_Figures`: draw the PNGs, answer ("ok", paths) or ("error", why)."""
    try:
        from .report.plot import loops

        conn.send(("ok", {k: str(v) for k, v in loops.dyno_figures(res, stage, prefix=prefix).items()}))
    except BaseException as e:  # every failure goes back to the parent as text
        conn.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        conn.close()


def _write_staged(res, damper, out: Path, stage: Path, plots, prefix=""):
    with _Figures(res, stage, prefix, plots) as figures:  # the PNGs are drawn meanwhile
        _write_files(res, damper, out, stage, figures.names, prefix)


def _write_files(res, damper, out: Path, stage: Path, figures: dict, prefix=""):
    """The run CSVs, ``fvc.csv``, ``report.html`` (given the figures' names) and ``summary.json``."""
    for r in res.runs:
        csv = stage / f"{prefix}{r.name}.csv"
        rr = r.result
        k = r.rec
        write_run_csv(
            csv,
            r.t,
            r.x,
            r.v,
            r.F,
            extra={
                **rr.pressure_columns(k),
                "gas_volume_cm3": rr.V_gas[k] * 1e6,
                **{f"lift_{n}_mm": a[k] * 1e3 for n, a in rr.lift.items()},
            },
        )
        r.summary["csv"] = str(out / csv.name)
    res.fvc.to_csv(stage / f"{prefix}fvc.csv")
    from . import report

    res.out_dir = out
    report.dyno_report(res, damper, figures, stage / f"{prefix}report.html")
    res.report = out / f"{prefix}report.html"
    (stage / f"{prefix}summary.json").write_text(json.dumps(res.summary(), indent=2, default=_jsonable))
