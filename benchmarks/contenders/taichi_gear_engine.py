"""The project itself, as a contender: one kernel launch over all points."""

from taichi_gear.integrate import run_points


def run(points, params, numerics, scheme=0):
    raw = run_points(points, params, numerics, max_hits=0, scheme=scheme)
    return {"strobe": raw.strobe, "counts": raw.counts, "counts_at": raw.counts_at,
            "tle": raw.tle, "monodromy": raw.monodromy, "status": raw.status}
