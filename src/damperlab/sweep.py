# SPDX-License-Identifier: Apache-2.0
r"""Design-space sweeps: one dyno program on many variants of one definition.

A sweep varies definition keys (the dotted keys ``--set`` takes, thesis aliases
included) over lists of values and runs the same dyno program
(:func:`damperlab.dyno.run`) on every resulting design:

* **full factorial** (default): every combination of the lists, the last key
  varying fastest; :math:`N = \prod_j n_j` designs;
* **Latin hypercube** (``lhs=N``): ``N`` designs between each list's minimum
  and maximum, from :class:`scipy.stats.qmc.LatinHypercube` (seeded).  With
  :math:`u_{ij} \in [0, 1)` the hypercube sample of design ``i`` and key ``j``,

  .. math::

      v_{ij} = \min_j + u_{ij} (\max_j - \min_j),

  and each of the ``N`` equal strata :math:`[k/N, (k+1)/N)` of every key holds
  exactly one design.

Every design's definition is built and validated before any run, so a bad key
or value stops the sweep at once, naming the ``--vary`` key.  The designs are
independent Dask tasks (:mod:`damperlab.cluster`: a LocalCluster of processes
by default, a scheduler address, or ``"serial"``).  A task runs
:func:`run_design`, a pure function of the validated definition, on a batch of
consecutive designs (:func:`batches`: about :data:`TASKS_PER_WORKER` tasks per
worker), so the results do not depend on where they ran, and a design costs one
Dask task only when there are few.

The outputs (:func:`write`): a table with one row per design (``sweep.parquet``
when :mod:`pyarrow` is importable, else ``sweep.csv``), ``sweep.json``, the F-v
families figure and ``report.html``.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import dyno, outputs
from .cluster import Cluster
from .definition import Definition, parse_value
from .errors import DamperlabError, DefinitionError
from .progress import bar as progress_bar

#: Run-summary entries left out of the table: the time a run took is not a
#: property of the design (and differs between two runs of the same design).
NOT_IN_TABLE = ("wall_time_s",)
#: Run-summary entries that describe the run rather than measure it (text).
TEXT_KEYS = ("name", "kind", "position", "group", "csv")
#: Columns of the whole program per design: (column, run-summary key, how the runs combine).
PROGRAM_COLUMNS = (
    ("program.peak_force_rebound_N", "peak_force_rebound_N", max),
    ("program.peak_force_compression_N", "peak_force_compression_N", min),
    ("program.dissipated_J", "dissipated_J", math.fsum),
    ("program.min_pressure_bar", "min_pressure_bar", min),
    ("program.cavitation", "cavitation", any),
)
COMMAND = "sweep"
#: Tasks per worker that a sweep on Dask submits (each a batch of consecutive designs).
#: One task per design cost 6-14 ms of scheduling per design on a 2-core machine (about
#: 57 ms a design for the table-1 program): two workers reached 0.67 of serial speed per
#: worker where two plain processes reached 0.95.  Eight batches per worker keep the load
#: balanced when the designs differ in cost.
TASKS_PER_WORKER = 8


# ------------------------------------------------------------------ the designs
def parse_vary(items) -> dict:
    """``KEY=V1,V2,...`` strings (the ``--vary`` flags) as ``{key: [values]}``.

    Each value is read as ``--set`` reads one (a TOML value: number, bool,
    string).  A key given twice, a missing ``=`` or an empty list is a
    :class:`~damperlab.errors.DamperlabError` naming the flag.
    """
    out: dict = {}
    for item in items or ():
        if "=" not in str(item):
            raise DamperlabError(f"--vary {item!r}: must read KEY=V1,V2,... (e.g. gas.preload_bar_gauge=4,6,8)")
        k, v = str(item).split("=", 1)
        k = k.strip()
        vals = [parse_value(x.strip()) for x in v.split(",") if x.strip()]
        if not k:
            raise DamperlabError(f"--vary {item!r}: the key is empty")
        if not vals:
            raise DamperlabError(f"--vary {k}: give at least one value, e.g. {k}=1,2")
        if k in out:
            raise DamperlabError(f"--vary {k}: the key is given twice; list all its values in one --vary")
        out[k] = vals
    return out


def factorial(vary: dict) -> list[dict]:
    """Every combination of the value lists, ``{key: value}`` each; the last key varies fastest."""
    keys = list(vary)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(vary[k] for k in keys))]


def latin_hypercube(vary: dict, n: int, seed: int = 0) -> list[dict]:
    r"""``n`` designs of a seeded Latin hypercube between each list's min and max.

    Design ``i``, key ``j``: :math:`v_{ij} = \min_j + u_{ij} (\max_j - \min_j)`
    with ``u`` from :class:`scipy.stats.qmc.LatinHypercube` ``(d, seed=seed)``;
    every key's ``n`` strata hold one design each.  Values are floats; every
    list must hold numbers.
    """
    from scipy.stats import qmc

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DamperlabError(f"--lhs {n!r}: the number of designs must be an integer >= 1")
    keys = list(vary)
    for k in keys:
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in vary[k]):
            raise DamperlabError(
                f"--vary {k}: --lhs samples between the values' min and max; give numbers, got {vary[k]!r}"
            )
    if not keys:
        return [{} for _ in range(n)]
    u = qmc.LatinHypercube(d=len(keys), seed=seed).random(n)
    lo = [float(min(vary[k])) for k in keys]
    hi = [float(max(vary[k])) for k in keys]
    return [{k: lo[j] + float(u[i, j]) * (hi[j] - lo[j]) for j, k in enumerate(keys)} for i in range(n)]


def designs(vary: dict, lhs: int | None = None, seed: int = 0) -> list[dict]:
    """The designs of a sweep: :func:`factorial` without ``lhs``, else :func:`latin_hypercube`."""
    if not vary:
        raise DamperlabError("--vary: give at least one KEY=V1,V2,... to sweep")
    return factorial(vary) if lhs is None else latin_hypercube(vary, lhs, seed)


def _settings_text(settings: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in settings.items())


def check_designs(base: Definition, settings_list: list[dict]) -> list[Definition]:
    """Every design's definition, built and validated before any run.

    Each varied key is first set alone (an unknown key, a path that is not a
    value), then every design as a whole (a value out of range, a geometry that
    does not fit).  A problem is a :class:`~damperlab.errors.DamperlabError`
    naming the ``--vary`` key, the design and the definition's own message.
    """
    keys = list(settings_list[0]) if settings_list else []
    template = base.data.get("damper", {}).get("template")
    for k in keys:
        trial = base.copy()
        try:
            trial.set(k, settings_list[0][k], validate=False)
        except DefinitionError as exc:
            raise DamperlabError(f"--vary {k}: {exc}") from None
    paths = {Definition.resolve(k, template): k for k in keys}
    if len(paths) < len(keys):
        raise DamperlabError("--vary: two keys name the same definition value (an alias and its path)")
    out = []
    for i, s in enumerate(settings_list):
        d = base.copy()
        try:
            d.apply(s)
        except DefinitionError as exc:
            k = paths.get(exc.key)
            flag = f"--vary {k}" if k is not None else "--vary " + ",".join(keys)
            raise DamperlabError(f"{flag}: design {i} of {len(settings_list)} ({_settings_text(s)}): {exc}") from None
        out.append(d)
    return out


# ------------------------------------------------------------------ one design
@dataclass
class RunOptions:
    """The dyno options every design runs with (:func:`damperlab.dyno.run`)."""

    settle_cycles: int = 3
    cycles: int = 5
    samples_per_cycle: int = 200
    rtol: float | None = None
    atol_bar: float | None = None


def run_design(definition: Definition, program, options: RunOptions) -> dict:
    """Run the program on one design: the dyno summary, or the error that stopped it.

    A pure function of its arguments (a Dask task).  Returns
    ``{"summary": {"program", "runs", "fvc"}}`` with each run's dyno summary and
    the FVC by the peak-velocity method, or ``{"error": message}`` (an error
    object need not survive the trip back from a worker; its text does).
    """
    from .model import Damper

    try:
        res = dyno.run(
            Damper(definition),
            program,
            settle_cycles=options.settle_cycles,
            cycles=options.cycles,
            samples_per_cycle=options.samples_per_cycle,
            plots=False,
            progress=False,
            rtol=options.rtol,
            atol_bar=options.atol_bar,
            outputs=dyno.SUMMARY_OUTPUTS,  # a row holds only the summaries and the FVC
        )
    except (DamperlabError, ValueError, RuntimeError, OSError) as exc:
        return {"error": str(exc).splitlines()[0] if str(exc) else type(exc).__name__}
    return {
        "summary": {
            "program": res.program,
            "runs": [dict(r.summary) for r in res.runs],
            "fvc": {
                "velocity_mm_s": res.fvc.velocity_mm_s.tolist(),
                "force_N": res.fvc.force_N.tolist(),
                "gas_force_N": float(res.fvc.gas_force_N),
            },
        }
    }


def _flat(summary: dict, prefix: str) -> dict:
    """A run summary's numbers as ``{prefix + key: value}`` (nested tables as ``key.sub``)."""
    out = {}
    for k, v in summary.items():
        if k in NOT_IN_TABLE or k in TEXT_KEYS:
            continue
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        elif isinstance(v, (bool, int, float)):
            out[prefix + k] = v
    return out


def table_row(index: int, settings: dict, summary: dict) -> dict:
    """One design's row: ``design``, each varied key, the program columns and ``<run>.<entry>`` per run.

    The program columns (:data:`PROGRAM_COLUMNS`) combine the runs: the largest
    rebound peak, the most negative compression peak, the summed dissipated
    energy, the lowest pressure, any cavitation.  The per-run columns are every
    number of the run's dyno summary but its wall time.
    """
    row: dict = {"design": index, **settings}
    runs = summary["runs"]
    for col, key, how in PROGRAM_COLUMNS:
        row[col] = how(r[key] for r in runs)
    for r in runs:
        row.update(_flat(r, f"{r['name']}."))
    return row


# ------------------------------------------------------------------ the sweep
@dataclass
class SweepResult:
    """A sweep's designs, each run's dyno summary, its table and where files went."""

    damper_name: str
    damper_file: str
    program: str
    keys: list
    method: str
    settings: list
    summaries: list
    rows: list
    scheduler: str = "serial (in-process)"
    wall_time_s: float = 0.0
    out_dir: Path | None = None
    table: Path | None = None
    table_format: str | None = None
    report: Path | None = None
    seed: int = 0
    extra: dict = field(default_factory=dict)
    #: The base definition every design starts from (the report lists its parameters).
    definition: Definition | None = None

    def to_dict(self) -> dict:
        """The JSON of ``damperlab sweep --json``: ``designs`` (``settings``, ``summary``) and ``table``.

        Non-finite numbers (an energy balance of a run without dissipation) are ``None``.
        """
        return _finite(
            {
                "damper": self.damper_name,
                "file": self.damper_file,
                "program": self.program,
                "method": self.method,
                "seed": self.seed,
                "keys": list(self.keys),
                "n_designs": len(self.settings),
                "designs": [
                    {"index": i, "settings": s, "summary": m}
                    for i, (s, m) in enumerate(zip(self.settings, self.summaries))
                ],
                "table": str(self.table) if self.table else None,
                "table_format": self.table_format,
                "report": str(self.report) if self.report else None,
                "scheduler": self.scheduler,
                "wall_time_s": self.wall_time_s,
            }
        )

    def dataframe(self):
        """The table as a :class:`pandas.DataFrame` (one row per design)."""
        import pandas as pd

        return pd.DataFrame(self.rows)


def _finite(o):
    """``o`` with every non-finite float (in dicts and lists) replaced by None."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def run_designs(definitions, program, options: RunOptions) -> list:
    """:func:`run_design` on each of ``definitions`` in turn (one Dask task of a sweep)."""
    return [run_design(d, program, options) for d in definitions]


def batches(n: int, n_workers: int, per_worker: int | None = None) -> list[range]:
    """Split designs ``0..n-1`` into consecutive batches, one Dask task each.

    ``k = min(n, n_workers * per_worker)`` batches (``per_worker`` default
    :data:`TASKS_PER_WORKER`) whose sizes differ by at most one (the first
    ``n mod k`` hold one design more).

    >>> [list(b) for b in batches(5, 1, 2)]
    [[0, 1, 2], [3, 4]]
    """
    per = TASKS_PER_WORKER if per_worker is None else int(per_worker)
    k = max(1, min(n, max(1, int(n_workers)) * per))
    size, extra = divmod(n, k)
    out, start = [], 0
    for i in range(k):
        stop = start + size + (1 if i < extra else 0)
        out.append(range(start, stop))
        start = stop
    return out


def _evaluate(defns, program, options, cluster: Cluster, progress: bool) -> list:
    """``run_design`` on every design: in order in this process, or as Dask tasks of batches."""
    out: list = [None] * len(defns)
    with progress_bar(len(defns), "sweep", unit="design", enabled=progress) as bar:
        if cluster.client is None:
            for i, d in enumerate(defns):
                out[i] = run_design(d, program, options)
                bar.update(1)
            return out
        from dask.distributed import as_completed

        client = cluster.client
        prog_f = client.scatter(program, broadcast=True)
        parts = batches(len(defns), cluster.n_workers)
        futs = [client.submit(run_designs, [defns[i] for i in b], prog_f, options, pure=False) for b in parts]
        index = {f.key: b for f, b in zip(futs, parts)}
        for f in as_completed(futs):
            b = index[f.key]
            out[b.start : b.stop] = f.result()
            bar.update(len(b))
    return out


def run_sweep(
    damper,
    vary: dict,
    program="table1",
    lhs: int | None = None,
    scheduler=None,
    seed: int = 0,
    n_workers: int | None = None,
    overrides=None,
    settle_cycles: int = 3,
    cycles: int = 5,
    samples_per_cycle: int = 200,
    rtol: float | None = None,
    atol_bar: float | None = None,
    out_dir=None,
    force: bool = False,
    plots: bool = True,
    progress: bool = True,
) -> SweepResult:
    """Run a dyno program on every design of a sweep.

    Parameters
    ----------
    damper : str, Path, Definition or damperlab.Damper
        The definition every design starts from: a built-in name or a file
        (with ``overrides``), or a loaded one.
    vary : dict
        ``{key: [values]}``: dotted definition keys as ``--set`` takes them
        (``gas.preload_bar_gauge``, ``valves.piston_rebound.stack.shims[0].thickness_mm``,
        ``K1``), or ``KEY=V1,V2`` strings (:func:`parse_vary`).
    program : str, path or dyno.Program
        The dyno program every design runs (default ``table1``).
    lhs : int, optional
        ``N`` designs of a Latin hypercube between each list's min and max
        (:func:`latin_hypercube`); default: the full factorial.
    scheduler : None, str or dask.distributed.Client
        Where the designs run (:mod:`damperlab.cluster`): ``None`` a LocalCluster
        of ``n_workers`` processes (default: the cores), an address, or ``"serial"``.
    seed : int
        Seed of the Latin hypercube.
    n_workers : int, optional
        Worker processes of the LocalCluster.
    overrides : dict or list of str, optional
        ``--set`` values applied to the base definition before the sweep.
    settle_cycles, cycles, samples_per_cycle, rtol, atol_bar
        The dyno options (:func:`damperlab.dyno.run`).
    out_dir : str or Path, optional
        Where to write the table, ``sweep.json``, the figure and ``report.html``
        (:func:`write`; refused before any run when it holds foreign files).
    force : bool
        Write into an ``out_dir`` holding files damperlab did not write (they are kept).
    plots : bool
        Draw the F-v families figure into the report.
    progress : bool
        Progress bar with the total and the time left on stderr when it is a terminal.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> from damperlab.sweep import run_sweep
    >>> res = run_sweep("damper_a", {"gas.preload_bar_gauge": [4.0, 8.0]}, program="low_speed",
    ...                 scheduler="serial", progress=False)
    >>> [s["gas.preload_bar_gauge"] for s in res.settings]
    [4.0, 8.0]
    """
    from .definition import resolve_path
    from .model import Damper

    t0 = time.perf_counter()
    if isinstance(vary, (list, tuple)):
        vary = parse_vary(vary)
    vary = {str(k): list(v) for k, v in dict(vary).items()}
    if isinstance(damper, Damper):
        base = damper.definition.copy()
        if overrides:
            base.apply(overrides)
    elif isinstance(damper, Definition):
        base = damper.copy()
        if overrides:
            base.apply(overrides)
    else:
        base = Definition.load(resolve_path(damper), overrides or None)
    settings = designs(vary, lhs, seed)
    defns = check_designs(base, settings)
    prog = dyno.load_program(program)
    for spec in prog.runs:  # refuse bad run options before any design runs
        dyno.check_run_options(spec, settle_cycles, cycles, samples_per_cycle)
    if out_dir is not None:
        outputs.check_folder(out_dir, COMMAND, force)
    options = RunOptions(settle_cycles, cycles, samples_per_cycle, rtol, atol_bar)
    with Cluster(scheduler, n_workers) as cluster:
        results = _evaluate(defns, prog, options, cluster, progress)
        where = cluster.description
    for i, r in enumerate(results):
        if "error" in r:
            raise DamperlabError(f"design {i} ({_settings_text(settings[i])}): {r['error']}")
    summaries = [r["summary"] for r in results]
    res = SweepResult(
        damper_name=base.name,
        damper_file=base.file,
        program=prog.name,
        keys=list(vary),
        method="factorial" if lhs is None else f"latin hypercube ({lhs} designs, seed {seed})",
        settings=settings,
        summaries=summaries,
        rows=[table_row(i, s, m) for i, (s, m) in enumerate(zip(settings, summaries))],
        scheduler=where,
        seed=seed,
        definition=base,
    )
    res.wall_time_s = time.perf_counter() - t0
    if out_dir is not None:
        write(res, out_dir, force=force, plots=plots)
    return res


# ------------------------------------------------------------------ files
def parquet_available() -> bool:
    """True when :mod:`pyarrow` is importable (the table is then Parquet, else CSV)."""
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None


def write_table(res: SweepResult, path_stem: Path) -> tuple[Path, str]:
    """Write the table beside ``path_stem``: ``.parquet`` with pyarrow, else ``.csv``; returns (path, format)."""
    df = res.dataframe()
    if parquet_available():
        path = path_stem.with_suffix(".parquet")
        df.to_parquet(path, engine="pyarrow", index=False)
        return path, "parquet"
    path = path_stem.with_suffix(".csv")
    df.to_csv(path, index=False)
    return path, "csv"


def _jsonable(o):
    import numpy as np

    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    return str(o)


def write(res: SweepResult, out_dir, force: bool = False, plots: bool = True) -> SweepResult:
    """Write ``sweep.parquet`` (or ``sweep.csv``), ``sweep.json``, ``fv_families.png`` and ``report.html``.

    The files are staged and moved in together (:class:`damperlab.outputs.OutputFolder`),
    so a rerun replaces a previous sweep's files and removes its stale ones.
    """
    out = Path(out_dir)
    with outputs.OutputFolder(out, COMMAND, force=force) as of:
        table, fmt = write_table(res, of.stage / "sweep")
        res.table, res.table_format, res.out_dir = out / table.name, fmt, out
        res.report = out / "report.html"
        figures = {}
        if plots:
            from .report.plot import loops

            curves = [(s["fvc"]["velocity_mm_s"], s["fvc"]["force_N"], s["fvc"]["gas_force_N"]) for s in res.summaries]
            figures["fv_families"] = loops.fv_families(
                curves, of.stage / "fv_families.png", title=f"{res.damper_name}: F-v of {len(curves)} designs"
            )
        from . import report

        report.sweep_report(res, figures, of.stage / "report.html")
        text = json.dumps(res.to_dict(), indent=1, default=_jsonable, allow_nan=False)
        (of.stage / "sweep.json").write_text(text)
    return res


__all__ = [
    "RunOptions",
    "SweepResult",
    "check_designs",
    "designs",
    "factorial",
    "latin_hypercube",
    "parse_vary",
    "run_design",
    "run_sweep",
    "table_row",
    "write",
    "write_table",
]
