"""Write tests/data/basin_reference.json: the reference integrator's (tests/reference.py,
scipy DOP853 with located events) code and end state for each start of a 16×16 grid of
initial states (x0, v0) in [-1.5, 1.5]² at the bistable point (ω, F, ε) = (2.0, 0.1, 0.2),
after the default 500 + 100 mesh periods. About 7 s a start; run it on all cores:

    python tests/make_basin_reference.py [--processes N]

The code is read from the reference's own records: the least n ≤ 8 with the last 100
strobe points repeating after n periods within 1e-6, and the crossings of Ds, −Ds, Dd, −Dd
towards the back side (v < 0) over the last K·n periods divided by K (MODEL.md §5)."""

import argparse
import json
import multiprocessing
from pathlib import Path

import numpy as np
from make_code_reference import code_from_records
from reference import reference_orbit

POINT = {"omega": 2.0, "F": 0.1, "eps": 0.2}
SIDE, BOX = 16, (-1.5, 1.5)
TRANSIENT, RECORD, N_MAX, TOL = 500, 100, 8, 1e-6
OUT = Path(__file__).parent / "data" / "basin_reference.json"


def reference_code(start):
    x0, v0 = start
    ref = reference_orbit(**POINT, x0=x0, v0=v0, n_periods=TRANSIENT + RECORD)
    code = code_from_records(ref, POINT["omega"], TRANSIENT, RECORD, N_MAX, TOL)
    return {"x0": x0, "v0": v0, "code": code, "end": [float(c) for c in ref["strobe"][-1]]}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--processes", type=int, default=multiprocessing.cpu_count())
    args = parser.parse_args()
    axis = np.linspace(*BOX, SIDE)
    starts = [(float(x0), float(v0)) for v0 in axis for x0 in axis]  # rows of v0
    with multiprocessing.Pool(args.processes) as pool:
        cells = pool.map(reference_code, starts, chunksize=4)
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps({"point": POINT, "side": SIDE, "box": BOX,
                               "transient": TRANSIENT, "record": RECORD,
                               "cells": cells}, indent=0) + "\n")
    codes, counts = np.unique([c["code"] for c in cells], return_counts=True)
    print(OUT, dict(zip(codes.tolist(), counts.tolist())))


if __name__ == "__main__":
    main()
