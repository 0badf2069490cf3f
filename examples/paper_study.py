"""Which model the paper ran: the four combinations of the two switches (backlash
time-varying | constant, free damping off | on) on both presets, both countings, ω swept
up and down at F = 0.13, ε = 0.25 (MODEL.md §9), and the codes at the paper's eight
example points beside the paper's. Run from the repository root:

    python examples/paper_study.py [--out outputs/paper_study] [--only-tables]

Each sweep is the `taichi-gear sweep` command it prints, run in this process; its wall
time is measured around it. The sweeps for the codes run without continuation
(--no-bifurcations); those of the `sections` counting, swept up, run again with it, to
locate the bifurcations beside the paper's A–F. The tables (markdown) go to stdout and to
OUT/tables.md. --only-tables reads the files of an earlier run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

#: The paper's codes at its example points (MODEL.md §9).
PAPER = {0.2: "1-0-0-0-0", 0.5: "1-1-0-0-0", 0.68: "1-1-1-1-1", 0.74: "1-1-0-1-0",
         0.87: "2-2-0-2-0", 1.05: "chaos", 1.75: "3-1-1-1-1", 2.0: "1-1-0-1-0"}
COMBINATIONS = {  # name: (backlash, free damping)
    "five-state": ("time-varying", "off"),
    "constant backlash": ("constant", "off"),
    "free damping": ("time-varying", "on"),
    "both": ("constant", "on"),
}
PRESETS = ("piecewise", "paper")
COUNTINGS = ("sections", "events")
DIRECTIONS = ("up", "down")
SPAN, NUM = (0.2, 3.0), 561


def job_name(preset, combination, counting, direction, located=False):
    name = f"{preset}_{combination.replace(' ', '-')}_{counting}_{direction}"
    return name + ("_located" if located else "")


def command(preset, combination, counting, direction, out: Path, located=False) -> list:
    backlash, damping = COMBINATIONS[combination]
    start, stop = SPAN if direction == "up" else SPAN[::-1]
    args = ["sweep", "--param", "omega", "--start", f"{start:g}", "--stop", f"{stop:g}",
            "--num", str(NUM), "--F", "0.13", "--eps", "0.25", "--preset", preset,
            "--backlash", backlash, "--free-damping", damping, "--counting", counting,
            "--out", str(out / (job_name(preset, combination, counting, direction,
                                         located) + ".h5"))]
    return args if located else args + ["--no-bifurcations"]


def run_all(out: Path) -> dict:
    from taichi_gear_cli.main import main

    out.mkdir(parents=True, exist_ok=True)
    times = {}
    jobs = [(p, c, n, d, False) for p in PRESETS for c in COMBINATIONS for n in COUNTINGS
            for d in DIRECTIONS]
    jobs += [(p, c, "sections", "up", True) for p in PRESETS for c in COMBINATIONS]
    for job in jobs:
        args = command(*job[:4], out, located=job[4])
        print("taichi-gear " + " ".join(args), flush=True)
        started = time.perf_counter()
        if main(args) != 0:
            raise SystemExit(f"failed: {' '.join(args)}")
        times[job_name(*job)] = time.perf_counter() - started
    (out / "times.txt").write_text("".join(f"{k} {v:.1f}\n" for k, v in times.items()))
    return times


def codes_at_examples(path: Path) -> list:
    from taichi_gear.jobs.sweep import SweepResult

    s = SweepResult.load(path)
    return [str(s.code[int(np.argmin(np.abs(s.values - w)))]) for w in PAPER]


def tables(out: Path, times: dict) -> str:
    head = "| variant | " + " | ".join(f"{w:g}" for w in PAPER) + " | matches | time |"
    lines = [head, "|" + "---|" * (len(PAPER) + 3),
             "| **paper** | " + " | ".join(PAPER.values()) + " | | |"]
    score = {}
    for p in PRESETS:
        for c in COMBINATIONS:
            for n in COUNTINGS:
                for d in DIRECTIONS:
                    name = job_name(p, c, n, d)
                    got = codes_at_examples(out / f"{name}.h5")
                    hits = [g == want for g, want in zip(got, PAPER.values())]
                    score[(p, c, n, d)] = sum(hits)
                    cells = [f"**{g}**" if h else g for g, h in zip(got, hits)]
                    lines.append(f"| {p} / {c} / {n} / {d} | " + " | ".join(cells)
                                 + f" | {sum(hits)} | {times.get(name, float('nan')):.1f} s |")
    lines += ["", "| preset / switches / counting | up | down | both directions |",
              "|---|---|---|---|"]
    for p in PRESETS:
        for c in COMBINATIONS:
            for n in COUNTINGS:
                up, down = score[(p, c, n, "up")], score[(p, c, n, "down")]
                lines.append(f"| {p} / {c} / {n} | {up} | {down} | {up + down} of 16 |")
    return "\n".join(lines) + "\n"


def located(out: Path, times: dict) -> str:
    """The located bifurcations of the sections / up sweeps, on stable orbits or the
    simulated attractor, as `taichi-gear bifurcations` lists them."""
    from taichi_gear.analysis.bifurcations import table
    from taichi_gear.jobs.sweep import SweepResult

    text = []
    for p in PRESETS:
        for c in COMBINATIONS:
            name = job_name(p, c, "sections", "up", True)
            s = SweepResult.load(out / f"{name}.h5")
            text.append(f"### {p} / {c} / sections / up ({len(s.bifurcations)} located, "
                        f"{times.get(name, float('nan')):.0f} s)\n\n```\n"
                        f"{table(s.bifurcations, 'omega')}\n```\n")
    return "\n".join(text)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, default=Path("outputs/paper_study"))
    parser.add_argument("--only-tables", action="store_true")
    args = parser.parse_args()
    if args.only_tables:
        times = dict(line.split() for line in (args.out / "times.txt").read_text().splitlines())
        times = {k: float(v) for k, v in times.items()}
    else:
        times = run_all(args.out)
    text = tables(args.out, times)
    (args.out / "tables.md").write_text(text + "\n" + located(args.out, times))
    print(text)


if __name__ == "__main__":
    main()
