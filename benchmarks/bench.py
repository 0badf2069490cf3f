"""Benchmark: the same workload with each contender, side by side, in one run.

    python -m benchmarks.bench [--size 64] [--repeat 3] [--only c_engine,numba_engine,...]

Workload (benchmarks/workload.py): a size×size ω×F map, ω ∈ [0.2, 2], F ∈ [0.02, 0.2],
ε = 0.25, 200 transient + 100 recorded mesh periods, 256 RK4 steps per period, Lyapunov
on and off. Every contender runs in its own process (so the whole-process time includes
start-up and loading compiled code); before any speed is printed, its codes are compared
with taichi_gear's at the periodic points (at least 99% must agree). The timed runs are
repeated in interleaved rounds (--repeat, default 3); the table gives median times and the
median and range of the per-round ratio of whole-process times to taichi_gear's.

Also measured beside them: taichi_gear with one point a thread (the GPU form, L = 1, which
prices the CPU's lane blocks), with the paper preset (moving contact surfaces, quadratic
table reads), and its SIMD bare stepping (fixed-step RK4 in the same lanes, no event
location, no sections: the limit proxy, which prices event location and recording); then
the targets (TARGET_OVER_SCALAR, TARGET_OF_BARE) met or not; and the fixed-step RK4 most
studies use (branch taken from each stage's x, sections at grid points), with its error
against the event-located solution at 4× the steps.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CONTENDERS = ("taichi_gear", "c_engine", "numba_engine", "numpy_engine")
LABELS = {"taichi_gear": "taichi_gear", "c_engine": "C (OpenMP, -O3 -march=native)",
          "numba_engine": "Numba @njit(parallel=True)", "numpy_engine": "NumPy (vectorised)",
          "taichi_one_lane": "taichi_gear, one point a thread",
          "taichi_paper": "taichi_gear, paper preset",
          "taichi_bare": "SIMD bare stepping (no events)",
          "taichi_fixed": "fixed-step RK4 (no events)",
          "taichi_exact": "exact integrator (in RK4 steps)"}
#: taichi_gear's own rows: (scheme: None for the engine, else benchmarks.fixed_step's
#: "fixed" or "bare"; lanes (None: the arch's); preset)
SCHEMES = {"taichi_gear": (None, None, "piecewise"), "taichi_one_lane": (None, 1, "piecewise"),
           "taichi_paper": (None, None, "paper"), "taichi_fixed": ("fixed", None, "piecewise"),
           "taichi_bare": ("bare", None, "piecewise"), "taichi_exact": ("exact", None, "piecewise")}
#: rows measured beside the contenders, not compared with them (the exact integrator's codes
#: are compared with the 1024-step solution in the accuracy section instead)
EXTRA_ROWS = ("taichi_one_lane", "taichi_paper", "taichi_bare", "taichi_exact")
#: the targets: taichi_gear at least this much faster than each scalar contender, and at
#: least this fraction of the SIMD bare stepping's speed
TARGET_OVER_SCALAR = 3.0
TARGET_OF_BARE = 0.7


def run_one(name: str, size: int, lyapunov: bool, steps: int | None, out: str) -> None:
    """In a child process: compile, run, save the outputs and the timings."""
    started = time.perf_counter()
    from benchmarks.workload import workload

    scheme, lanes, preset = SCHEMES.get(name, (None, None, "piecewise"))
    points, grid, consts, numerics, params = workload(size, size, preset)
    numerics = numerics.replace(lyapunov=lyapunov)
    if steps:
        from taichi_gear.mesh.presets import mesh_tables
        from taichi_gear.mesh.tables import build_step_grid

        numerics = numerics.replace(steps_per_period=steps)
        grid = build_step_grid(mesh_tables(params), steps)
    if name in SCHEMES:
        from taichi_gear.engine.launch import run_points

        def run(some):
            if scheme is None:
                return run_points(some, params, numerics, max_hits=0, lanes=lanes)
            if scheme == "exact":
                return run_points(some, params, numerics.replace(integrator="exact"),
                                  max_hits=0, lanes=lanes)
            from benchmarks.fixed_step import run_fixed_step

            return run_fixed_step(some, params, numerics, bare=scheme == "bare", lanes=lanes)

        def call():
            raw = run(points)
            return {"strobe": raw.strobe, "counts": raw.counts, "counts_at": raw.counts_at,
                    "tle": raw.tle, "monodromy": raw.monodromy, "status": raw.status,
                    "work": raw.work}

        t = time.perf_counter()
        run(points[:2])
        compile_s = time.perf_counter() - t
    else:
        try:
            module = importlib.import_module(f"benchmarks.contenders.{name}")
        except ModuleNotFoundError as missing:  # numba is not a dependency of the package
            Path(out).write_text(json.dumps({"skipped": f"no {missing.name}"}))
            return
        if hasattr(module, "available") and not module.available():
            Path(out).write_text(json.dumps({"skipped": "no C compiler"}))
            return
        t = time.perf_counter()
        if hasattr(module, "compile"):
            module.compile()
        compile_s = time.perf_counter() - t

        def call():
            return module.run(points, grid, consts, numerics.transient, numerics.record,
                              numerics.n_max, lyapunov)

    t = time.perf_counter()
    result = call()
    run_s = time.perf_counter() - t
    np.savez(out + ".npz", **{k: np.asarray(v) for k, v in result.items()})
    steps_total = points.shape[0] * (numerics.transient + numerics.record) * grid.steps
    Path(out).write_text(json.dumps({
        "compile_s": compile_s, "run_s": run_s, "in_process_s": time.perf_counter() - started,
        "steps": steps_total, "threads": os.cpu_count(),
    }))


def spawn(name, size, lyapunov, steps=None):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "result.json")
        cmd = [sys.executable, "-m", "benchmarks.bench", "--one", name, "--size", str(size),
               "--lyapunov", str(int(lyapunov)), "--result", out]
        if steps:
            cmd += ["--steps", str(steps)]
        t = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
        if done.returncode != 0:
            raise RuntimeError(f"{name} failed:\n{done.stderr[-2000:]}")
        info = json.loads(Path(out).read_text())
        if "skipped" in info:
            return info, None
        info["process_s"] = wall
        arrays = dict(np.load(out + ".npz"))
        return info, arrays


SLOW_RUN_S = 30.0  # a contender slower than this runs once: its ratio dwarfs the noise


def timed_rounds(names, size, lyapunov, repeat):
    """Each contender in its own process, `repeat` rounds, the order rotated every round.

    Interleaving spreads the machine's slow drifts (other jobs, frequency changes) over all
    contenders, so the per-round ratios to taichi_gear are fairer than one run of each.
    Returns the timings per contender and the arrays of its first run.
    """
    timings = {name: [] for name in names}
    first = {}
    for k in range(repeat):
        order = names[k % len(names):] + names[:k % len(names)]
        if k and timings["taichi_gear"][0]["run_s"] > SLOW_RUN_S:
            break  # the reference itself runs once: so does everyone, for one ratio each
        for name in order:
            if k and (first[name] is None or timings[name][0]["run_s"] > SLOW_RUN_S):
                continue
            info, arrays = spawn(name, size, lyapunov)
            timings[name].append(info)
            if k == 0:
                first[name] = arrays
    return timings, first


def summarise(runs, reference_runs):
    """Median times of a contender, and its whole-process time over taichi_gear's, per round."""
    ratios = [run["process_s"] / ref["process_s"] for run, ref in zip(runs, reference_runs)]
    run_s = float(np.median([r["run_s"] for r in runs]))
    return {"run_s": run_s, "process_s": float(np.median([r["process_s"] for r in runs])),
            "msteps": runs[0]["steps"] / run_s / 1e6, "ratio": float(np.median(ratios)),
            "ratio_min": min(ratios), "ratio_max": max(ratios), "rounds": len(runs)}


def classify_arrays(arrays, size, lyapunov):
    from types import SimpleNamespace

    from benchmarks.workload import workload
    from taichi_gear.analysis.classify import classify_run

    points, _, _, numerics, _ = workload(size, size)
    numerics = numerics.replace(lyapunov=lyapunov)
    return classify_run(SimpleNamespace(**arrays), points[:, 0], numerics)


def print_targets(rows) -> None:
    """The targets, from the medians of the interleaved rounds: taichi_gear's speed over
    each scalar contender and over one point a thread (run times; whole-process times,
    start-up included, in brackets), and as a share of the SIMD bare stepping (run times);
    the paper preset's speed beside it."""
    print()
    for lyapunov in (True, False):
        found = {r[1]: r[2] for r in rows if r[0] == lyapunov and r[2] is not None}
        full = found["taichi_gear"]
        setting = f"Lyapunov {'on' if lyapunov else 'off'}:"
        for name in ("c_engine", "numba_engine", "taichi_one_lane"):
            if name not in found:
                continue
            speedup = found[name]["run_s"] / full["run_s"]
            verdict = ""
            if name != "taichi_one_lane":
                verdict = (f"; target ≥ {TARGET_OVER_SCALAR:g}×: "
                           + ("met" if speedup >= TARGET_OVER_SCALAR else "NOT met"))
            print(f"{setting:14} {speedup:5.2f}× the speed of {LABELS[name]} "
                  f"({found[name]['ratio']:.2f}× in whole-process time{verdict})")
        share = found["taichi_bare"]["run_s"] / full["run_s"]
        verdict = "met" if share >= TARGET_OF_BARE else "NOT met"
        print(f"{setting:14} {share:5.2f}× the speed of SIMD bare stepping: event location "
              f"and recording cost {100 * (1 / share - 1):+.0f}% "
              f"(target ≥ {TARGET_OF_BARE:g}×: {verdict})")
        if "taichi_exact" in found:
            print(f"{setting:14} exact integrator {full['run_s'] / found['taichi_exact']['run_s']:.2f}× "
                  "the speed of RK4 at 256 steps a period")
        if "taichi_paper" in found:
            print(f"{setting:14} paper preset {found['taichi_paper']['msteps']:.1f} Msteps/s "
                  f"beside piecewise {full['msteps']:.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=64, help="map of size×size points")
    ap.add_argument("--only", default=",".join(CONTENDERS), help="comma-separated contenders")
    ap.add_argument("--repeat", type=int, default=3,
                    help="interleaved timing rounds (contenders over 30 s per run: one)")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--lyapunov", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--steps", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        run_one(args.one, args.size, bool(args.lyapunov), args.steps, args.result)
        return 0
    names = list(dict.fromkeys(n for n in args.only.split(",") if n))
    unknown = sorted(set(names) - set(CONTENDERS))
    if unknown or args.repeat < 1 or args.size < 2:
        ap.error(f"unknown contender {unknown[0]!r}" if unknown
                 else f"--repeat {args.repeat} / --size {args.size}: need --repeat ≥ 1, "
                      "--size ≥ 2")
    names = ["taichi_gear"] + [n for n in names if n != "taichi_gear"]  # the reference
    print(f"workload: {args.size}×{args.size} ω×F map, 200 + 100 mesh periods, 256 steps per "
          f"period; {os.cpu_count()} CPU threads; {args.repeat} interleaved round(s)")
    rows = []
    everyone = names + list(EXTRA_ROWS)
    for lyapunov in (True, False):
        timings, first = timed_rounds(everyone, args.size, lyapunov, args.repeat)
        ref_cls = classify_arrays(first["taichi_gear"], args.size, lyapunov)
        periodic = ref_cls.kind == 0
        for name in everyone:
            if first[name] is None:
                rows.append((lyapunov, name, None, timings[name][0]["skipped"]))
                continue
            agree = ""
            if name not in ("taichi_bare", "taichi_paper", "taichi_exact"):
                cls = classify_arrays(first[name], args.size, lyapunov)
                share = float((cls.code == ref_cls.code)[periodic].mean())
                agree = f"{100 * share:.1f}%"
                if share < 0.99:
                    agree += " FAIL"
            rows.append((lyapunov, name, summarise(timings[name], timings["taichi_gear"]), agree))
    print()
    header = (f"{'Lyapunov':8} {'contender':32} {'Msteps/s':>9} {'run s':>8} {'process s':>9} "
              f"{'time/taichi':>12} {'range':>12} {'codes agree':>12}")
    print(header)
    print("-" * len(header))
    for lyapunov, name, summary, agree in rows:
        label = LABELS.get(name, name)
        if summary is None:
            print(f"{'on' if lyapunov else 'off':8} {label:32} {'skipped: ' + agree}")
            continue
        spread = (f"{summary['ratio_min']:.2f}–{summary['ratio_max']:.2f}"
                  if summary["rounds"] > 1 else "")
        print(f"{'on' if lyapunov else 'off':8} {label:32} {summary['msteps']:9.1f} "
              f"{summary['run_s']:8.2f} {summary['process_s']:9.2f} {summary['ratio']:11.2f}× "
              f"{spread:>12} {agree:>12}")
    print_targets(rows)
    _, fine = spawn("taichi_gear", args.size, False, steps=1024)
    fine_cls = classify_arrays(fine, args.size, False)
    periodic = fine_cls.kind == 0
    print(f"\naccuracy at the {int(periodic.sum())} periodic points, against the event-located "
          "solution at 1024 steps per period:")
    for name in ("taichi_gear", "taichi_fixed", "taichi_exact"):
        info, arrays = spawn(name, args.size, False)
        cls = classify_arrays(arrays, args.size, False)
        err = np.abs(arrays["strobe"][periodic, -1] - fine["strobe"][periodic, -1]).max(axis=1)
        wrong = float((cls.code != fine_cls.code)[periodic].mean())
        rate = (f"{info['run_s']:6.2f} s" if name == "taichi_exact"
                else f"{info['steps'] / info['run_s'] / 1e6:6.1f} Msteps/s")
        print(f"  {LABELS[name]:32} {rate:>14}   strobe error median {np.median(err):.1e},"
              f" max {err.max():.1e}   wrong code at {100 * wrong:.1f}% of the points")
    print_exact_work(args.size)
    return 0


def print_exact_work(size: int) -> None:
    """The exact integrator's work a mesh period, against the work no integrator avoids:
    one closed-form piece per zone (two a period) and one per contact event."""
    _, arrays = spawn("taichi_exact", size, True)
    work = arrays["work"].sum(axis=0) / (arrays["work"].shape[0] * 300)
    from taichi_gear.engine.contract import W_EVALUATIONS, W_EVENTS, W_WHOLE

    print(f"\nexact integrator, per point and mesh period: {work[W_WHOLE]:.1f} grid steps "
          f"taken whole (one propagator each), {work[W_EVALUATIONS]:.1f} closed-form "
          f"evaluations in the located search; the limit, one piece per zone and per contact "
          f"event: {2 + work[W_EVENTS]:.1f} pieces ({work[W_EVENTS]:.1f} events)")


if __name__ == "__main__":
    sys.exit(main())
