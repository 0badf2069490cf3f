"""Write tests/data/code_reference.json: the reference integrator's (tests/reference.py,
scipy DOP853 with located events, sharing no code with the package) code at each parameter
point whose code a test asserts, so that those codes have a source other than the code
under test. A few seconds to a minute a point; run it on all cores:

    python tests/make_code_reference.py [--processes N]

The code is read from the reference's own records (MODEL.md §5, the `sections`
counting): the least n ≤ N_MAX with the last RECORD strobe points repeating after n
periods within TOL, and the crossings of Ds, −Ds, Dd, −Dd towards the back side (v < 0)
over the last K·n periods divided by K; "aperiodic" where no n repeats. Tests read it with
``reference_codes.reference_code(name)``."""

import argparse
import json
import multiprocessing
from pathlib import Path

import numpy as np
from reference import reference_orbit

TRANSIENT, RECORD, N_MAX, TOL = 500, 120, 16, 1e-6
OUT = Path(__file__).parent / "data" / "code_reference.json"

#: name → the point: ω, F, ε, and optionally x0, v0 (default 1, 0), transient, model, ζ.
#: The names say which test asserts the code.
POINTS = {
    # the most used point of the CLI, README and long-record tests; the flat ω sweep's ends
    "omega 0.6, F 0.1": {"omega": 0.6, "F": 0.1, "eps": 0.25},
    "omega 0.56, F 0.1": {"omega": 0.56, "F": 0.1, "eps": 0.25},
    # the Floquet and Lyapunov tests' periodic points
    "omega 0.8, F 0.15": {"omega": 0.8, "F": 0.15, "eps": 0.25},
    "omega 1.8, F 0.1": {"omega": 1.8, "F": 0.1, "eps": 0.25},
    "omega 3.0, F 0.1": {"omega": 3.0, "F": 0.1, "eps": 0.25},
    "traditional omega 1.8, F 0.1": {"omega": 1.8, "F": 0.1, "eps": 0.25,
                                     "model": "traditional"},
    "traditional omega 3.0, F 0.1": {"omega": 3.0, "F": 0.1, "eps": 0.25,
                                     "model": "traditional"},
    # aperiodic points of the Lyapunov, 0-1 and stages tests
    "omega 1.0, F 0.1": {"omega": 1.0, "F": 0.1, "eps": 0.25},
    "omega 1.0, F 0.13": {"omega": 1.0, "F": 0.13, "eps": 0.25},
    # either side of the period-doubling of the bifurcation tests (ω 0.78 … 0.808, F 0.15)
    "omega 0.78, F 0.15": {"omega": 0.78, "F": 0.15, "eps": 0.25},
    "omega 0.808, F 0.15": {"omega": 0.808, "F": 0.15, "eps": 0.25},
    # either side of the grazing of Dd near ω = 0.2226, F = 0.13
    "omega 0.2225, F 0.13": {"omega": 0.2225, "F": 0.13, "eps": 0.25},
    "omega 0.2245, F 0.13": {"omega": 0.2245, "F": 0.13, "eps": 0.25},
    # the ω sweep through the period-3 orbit's doubling near ω = 1.756, F = 0.13
    "omega 1.8, F 0.13": {"omega": 1.8, "F": 0.13, "eps": 0.25},
    "omega 1.745, F 0.13": {"omega": 1.745, "F": 0.13, "eps": 0.25},
    # either side of the grazings of the continuation tests, at ω = 2.2
    "omega 2.2, F 0.03": {"omega": 2.2, "F": 0.03, "eps": 0.25},
    # (from (1, 0) the motion at F = 0.02 reaches a 4-1-1-1-1 orbit; the branch's orbit is
    # reached from a strobe point of the followed sweep down from F = 0.03)
    "omega 2.2, F 0.02, on the followed branch": {"omega": 2.2, "F": 0.02, "eps": 0.25,
                                                  "x0": 0.36498056, "v0": 0.00213116},
    "omega 2.2, F 0.13, eps 0.25": {"omega": 2.2, "F": 0.13, "eps": 0.25},
    "omega 2.2, F 0.13, eps 0.08": {"omega": 2.2, "F": 0.13, "eps": 0.08},
    # the stable focus of the quasi-periodic test (ζ = 0.04)
    "omega 1.4, F 1, eps 0.1, zeta 0.04": {"omega": 1.4, "F": 1.0, "eps": 0.1,
                                           "zeta": 0.04},
    # the slowly settling points of the stages tests (their own 3000-period runs)
    "stages, slow at omega 1.946": {"omega": 1.9458646616541353, "F": 0.13076923076923078,
                               "eps": 0.25, "transient": 3000},
    "stages, slow at omega 1.188": {"omega": 1.1879699248120301, "F": 0.02180602006688963,
                               "eps": 0.25, "transient": 3000},
}


def code_from_records(ref, omega, transient, record=RECORD, n_max=N_MAX, tol=TOL):
    """The code the reference's records of transient + record periods give (see the
    module docstring)."""
    window = ref["strobe"][-record - 1:]
    n = next((k for k in range(1, n_max + 1)
              if np.all(np.abs(window[k:] - window[:-k]) <= tol)), 0)
    if n == 0:
        return "aperiodic"
    period = 2 * np.pi / omega
    repeats = record // n
    t_to = (transient + record) * period
    t_from = t_to - repeats * n * period
    counts = []
    for line in ("p", "q", "r", "s"):
        c = ref["crossings"][line]
        back = (c["t"] > t_from) & (c["t"] <= t_to) & (c["v"] < 0)
        counts.append(round(float(back.sum()) / repeats))
    return "-".join(map(str, (n, *counts)))


def reference_code(item):
    name, point = item
    point = dict(point)
    transient = point.pop("transient", TRANSIENT)
    x0, v0 = point.pop("x0", 1.0), point.pop("v0", 0.0)
    ref = reference_orbit(**point, x0=x0, v0=v0, n_periods=transient + RECORD)
    return name, {**point, "x0": x0, "v0": v0, "transient": transient,
                  "code": code_from_records(ref, point["omega"], transient)}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--processes", type=int, default=multiprocessing.cpu_count())
    args = parser.parse_args()
    with multiprocessing.Pool(args.processes) as pool:
        found = dict(pool.map(reference_code, POINTS.items(), chunksize=1))
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps({"record": RECORD, "n_max": N_MAX, "tol": TOL,
                               "points": {k: found[k] for k in POINTS}}, indent=1) + "\n")
    for name in POINTS:
        print(f"{found[name]['code']:>12}  {name}")


if __name__ == "__main__":
    main()
