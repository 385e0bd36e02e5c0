# SPDX-License-Identifier: Apache-2.0
"""Benchmark: a 200-design sweep of the 16-run table-1 program, serial against a LocalCluster.

Damper A, a seeded Latin hypercube over the gas preload (3-8 bar) and the
rebound and compression valve gains K1, K3 (0.8-1.2); none of them changes a
shim stack, so the lift tables are solved once (warm cache) before anything is
timed and every design costs the same 16 dyno runs.  The same designs run
serially in this process and then on a LocalCluster of 1, 2, ..., n_cores
worker processes (one thread each).  The cluster is started before its timer
(its start-up is printed apart) and each cluster's rows are checked to equal
the serial rows bit for bit.

Prints, per worker count, the wall time, the speed-up against the serial run
of this same script and the ratio speed-up / workers against the target
(>= 0.8, i.e. at least 80 % parallel efficiency), and whether it is met, with
the machine's load average (other processes share the cores).  Every
configuration runs once per round (``--repeat`` rounds, interleaved, so that a
drift of the machine's speed touches all of them alike) and the best round
counts, for the serial reference as for the clusters.  The same designs
also run in 1, 2, ... plain processes started together (no Dask at all): their
speed-up is the ceiling of the cores themselves, and the script prints how much
of it the Dask cluster reaches.  As the wall
times of a loaded machine say little, it also prints the CPU seconds per
design on the workers against those of the serial run: their ratio bounds the
speed-up per worker on idle cores.  It prints; it never asserts.

    python benchmarks/bench_sweep.py [--designs 200] [--max-workers N] [--program table1] [--repeat 3]   # after pip install .
"""

import argparse
import os
import time

TARGET = 0.8  # speed-up per worker


def _load():
    try:
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average unknown"


def _warm(definition, program):
    """One design on a worker before the timer starts (its imports, its first compile)."""
    from damperlab import sweep

    sweep.run_design(definition, program, sweep.RunOptions(settle_cycles=0, cycles=1))


def _cpu_s():
    """CPU seconds of this process (user + system); on a worker, the worker's."""
    t = os.times()
    return t.user + t.system


def _plain_share(definitions, program, options, barrier, out):
    """One plain process of :func:`plain_processes`: warm up, wait for the others, run its designs."""
    from damperlab import sweep

    sweep.run_design(definitions[0], program, options)  # imports, first compile: before the timer
    barrier.wait()
    t0, c0 = time.perf_counter(), _cpu_s()
    for d in definitions:
        sweep.run_design(d, program, options)
    out.put((time.perf_counter() - t0, _cpu_s() - c0))


def plain_processes(nw, definitions, program, options):
    """The machine's own ceiling: ``nw`` independent processes (no Dask, no scheduler, no
    transfers), each running its share of the designs in order, started together.

    Returns the wall time until the last one finished and their CPU seconds in total.  Its
    speed-up against one process bounds what any scheduler can reach on these cores: two
    vCPUs that share a physical core, or a shared memory bus, slow each process down.
    """
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    barrier, out = ctx.Barrier(nw), ctx.Queue()
    shares = [definitions[i::nw] for i in range(nw)]
    procs = [ctx.Process(target=_plain_share, args=(sh, program, options, barrier, out)) for sh in shares]
    for p in procs:
        p.start()
    got = [out.get() for _ in procs]
    for p in procs:
        p.join()
    return max(w for w, _ in got), sum(c for _, c in got)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=200, help="designs of the hypercube (default: 200)")
    ap.add_argument(
        "--max-workers", type=int, default=os.cpu_count() or 1, help="largest worker count (default: cores)"
    )
    ap.add_argument("--program", default="table1", help="dyno program (default: table1, 16 runs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="rounds; every configuration runs once a round and its best time counts (default: 3)",
    )
    a = ap.parse_args(argv)

    from damperlab import Damper, dyno, sweep
    from damperlab.cluster import Cluster
    from damperlab.sweep import run_sweep

    vary = {"gas.preload_bar_gauge": [3.0, 8.0], "K1": [0.8, 1.2], "K3": [0.8, 1.2]}
    base = Damper.load("damper_a")
    base.compile()  # the lift tables, once: the varied keys leave every stack as it is
    kw = dict(program=a.program, lhs=a.designs, seed=a.seed, progress=False)
    print(f"{a.designs} designs of program {a.program} on damper_a ({os.cpu_count()} cores; {_load()})")
    print(f"{a.repeat} rounds; each round runs every configuration once; the best of the rounds counts")

    run_sweep(base, vary, scheduler="serial", **{**kw, "lhs": 2})  # warm-up: imports, first compile
    defns = sweep.check_designs(base.definition, sweep.designs(vary, a.designs, a.seed))
    prog = dyno.load_program(a.program)
    counts = range(1, a.max_workers + 1)
    # best (wall s, CPU s) of each configuration over the rounds
    best: dict = {}

    def keep(key, t, c):
        if key not in best or t < best[key][0]:
            best[key] = (t, c)

    serial_rows = None
    for rnd in range(1, a.repeat + 1):
        t0, c0 = time.perf_counter(), _cpu_s()
        serial = run_sweep(base, vary, scheduler="serial", **kw)
        keep("serial", time.perf_counter() - t0, _cpu_s() - c0)
        serial_rows = serial_rows or serial.rows
        for nw in counts:
            with Cluster(None, n_workers=nw) as cluster:  # the LocalCluster a sweep starts by default
                cluster.client.wait_for_workers(nw)
                cluster.client.run(_warm, base.definition, a.program)  # as for serial: imports, a first design
                t0, w0 = time.perf_counter(), cluster.client.run(_cpu_s)
                res = run_sweep(base, vary, scheduler=cluster.client, **kw)
                t = time.perf_counter() - t0
                keep(nw, t, sum(cluster.client.run(_cpu_s).values()) - sum(w0.values()))
            same = len(serial_rows) == len(res.rows) and all(
                list(x) == list(y) and all(x[k] == y[k] or (x[k] != x[k] and y[k] != y[k]) for k in x)
                for x, y in zip(serial_rows, res.rows)
            )
            if not same:
                print(f"round {rnd}: the rows of {nw} worker(s) differ from the serial rows")
        for nw in counts:  # the ceiling of the cores themselves: plain processes, no Dask
            keep(("plain", nw), *plain_processes(nw, defns, prog, sweep.RunOptions()))
        print(
            f"round {rnd}: serial {best['serial'][0]:.2f} s best so far; "
            + ", ".join(f"{nw} worker(s) {best[nw][0]:.2f} s" for nw in counts)
            + f"; {_load()}",
            flush=True,
        )

    t_ref, c_serial = best["serial"]
    print(f"serial            {t_ref:8.2f} s  ({t_ref / a.designs * 1e3:.0f} ms per design)")
    for nw in counts:
        t = best[nw][0]
        speedup = t_ref / t
        ratio = speedup / nw
        print(
            f"{nw} worker{'s' if nw > 1 else ' '}         {t:8.2f} s  speed-up {speedup:5.2f} x against serial, "
            f"{ratio:4.2f} per worker (target >= {TARGET}: {'met' if ratio >= TARGET else 'NOT met'}); "
            f"rows identical to serial in every round unless said above"
        )
    for nw in counts:
        t, c = best[("plain", nw)]
        line = f"{nw} plain process{'es' if nw > 1 else '  '} {t:8.2f} s  (no Dask, CPU {c / a.designs * 1e3:.0f} ms per design)"
        if nw > 1:
            ceiling = best[("plain", 1)][0] / t
            line += (
                f": speed-up {ceiling:5.2f} x against one, {ceiling / nw:4.2f} per process, the cores' own "
                f"ceiling; Dask reaches {t_ref / best[nw][0] / ceiling:.0%} of it"
            )
        print(line)
    # load-independent: CPU seconds per design in this process and on the workers; on idle
    # cores the speed-up with n workers is at most n x (serial CPU / worker CPU)
    for nw in counts:
        c = best[nw][1]
        print(
            f"{nw} worker{'s' if nw > 1 else ' '}: CPU {c / a.designs * 1e3:.0f} ms per design on the workers "
            f"against {c_serial / a.designs * 1e3:.0f} ms serial (best rounds): idle-core bound of the speed-up "
            f"per worker {c_serial / c:.2f}"
        )
    print(_load())


if __name__ == "__main__":
    main()
