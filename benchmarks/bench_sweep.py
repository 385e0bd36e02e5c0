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
the machine's load average (other processes share the cores).  The same designs
also run in 1, 2, ... plain processes started together (no Dask at all): their
speed-up is the ceiling of the cores themselves, and the script prints how much
of it the Dask cluster reaches.  As the wall
times of a loaded machine say little, it also prints the CPU seconds per
design on the workers against those of the serial run: their ratio bounds the
speed-up per worker on idle cores.  It prints; it never asserts.

    python benchmarks/bench_sweep.py [--designs 200] [--max-workers N] [--program table1]   # after pip install .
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
    a = ap.parse_args(argv)

    from damperlab import Damper
    from damperlab.cluster import Cluster
    from damperlab.sweep import run_sweep

    vary = {"gas.preload_bar_gauge": [3.0, 8.0], "K1": [0.8, 1.2], "K3": [0.8, 1.2]}
    base = Damper.load("damper_a")
    base.compile()  # the lift tables, once: the varied keys leave every stack as it is
    kw = dict(program=a.program, lhs=a.designs, seed=a.seed, progress=False)
    print(f"{a.designs} designs of program {a.program} on damper_a ({os.cpu_count()} cores; {_load()})")

    run_sweep(base, vary, scheduler="serial", **{**kw, "lhs": 2})  # warm-up: imports, first compile

    def timed_serial():
        t0, c0 = time.perf_counter(), _cpu_s()
        res = run_sweep(base, vary, scheduler="serial", **kw)
        cpu["serial"] = cpu.get("serial", 0.0) + _cpu_s() - c0
        return res, time.perf_counter() - t0

    cpu: dict = {}
    serial, t_serial = timed_serial()
    n_runs = sum(len(s["runs"]) for s in serial.summaries)
    print(f"serial            {t_serial:8.2f} s  ({n_runs} dyno runs, {t_serial / a.designs * 1e3:.0f} ms per design)")
    times = {}
    for nw in range(1, a.max_workers + 1):
        t0 = time.perf_counter()
        with Cluster(None, n_workers=nw) as cluster:  # the LocalCluster a sweep starts by default
            cluster.client.wait_for_workers(nw)
            cluster.client.run(_warm, base.definition, a.program)  # as for serial: imports, a first design
            t_start = time.perf_counter() - t0
            t0, w0 = time.perf_counter(), cluster.client.run(_cpu_s)
            res = run_sweep(base, vary, scheduler=cluster.client, **kw)
            t = time.perf_counter() - t0
            cpu[nw] = sum(cluster.client.run(_cpu_s).values()) - sum(w0.values())
        times[nw] = (t, t_start)
        same = all(
            list(x) == list(y) and all(x[k] == y[k] or (x[k] != x[k] and y[k] != y[k]) for k in x)
            for x, y in zip(serial.rows, res.rows)
        ) and len(serial.rows) == len(res.rows)
        print(
            f"{nw} worker{'s' if nw > 1 else ' '}         {t:8.2f} s  (cluster start {t_start:.1f} s apart); "
            f"rows identical to serial: {'yes' if same else 'NO'}; {_load()}"
        )
    # the ceiling of the cores themselves: the same designs in plain processes, no Dask
    from damperlab import dyno, sweep

    defns = sweep.check_designs(base.definition, sweep.designs(vary, a.designs, a.seed))
    prog = dyno.load_program(a.program)
    plain = {nw: plain_processes(nw, defns, prog, sweep.RunOptions()) for nw in range(1, a.max_workers + 1)}
    for nw, (t, c) in plain.items():
        print(
            f"{nw} plain process{'es' if nw > 1 else '  '} {t:8.2f} s  (no Dask: the designs split in {nw}, "
            f"CPU {c / a.designs * 1e3:.0f} ms per design); {_load()}"
        )
    _, t_serial2 = timed_serial()  # again: the load of a shared machine drifts
    t_ref = 0.5 * (t_serial + t_serial2)
    print(f"serial again      {t_serial2:8.2f} s  (reference: the mean of both serial runs, {t_ref:.2f} s)")
    for nw, (t, _) in times.items():
        speedup = t_ref / t
        ratio = speedup / nw
        print(
            f"{nw} worker{'s' if nw > 1 else ' '}: speed-up {speedup:5.2f} x against serial, {ratio:4.2f} per worker "
            f"(target >= {TARGET}: {'met' if ratio >= TARGET else 'NOT met'})"
        )
    for nw, (t, _) in plain.items():
        if nw > 1:
            ceiling = plain[1][0] / t
            print(
                f"{nw} plain processes: speed-up {ceiling:5.2f} x against one, {ceiling / nw:4.2f} per process: the "
                f"cores' own ceiling; Dask reaches {t_ref / times[nw][0] / ceiling:.0%} of it"
            )
    # load-independent: CPU seconds per design in this process and on the workers; on idle
    # cores the speed-up with n workers is at most n x (serial CPU / worker CPU)
    c_serial = cpu["serial"] / 2
    for nw in times:
        print(
            f"{nw} worker{'s' if nw > 1 else ' '}: CPU {cpu[nw] / a.designs * 1e3:.0f} ms per design on the workers "
            f"against {c_serial / a.designs * 1e3:.0f} ms serial: idle-core bound of the speed-up per worker "
            f"{c_serial / cpu[nw]:.2f}"
        )
    print(_load())


if __name__ == "__main__":
    main()
