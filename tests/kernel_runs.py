"""Small helpers for the tests: run the kernel on a few points and classify them."""

import numpy as np

from taichi_gear.analysis.classify import classify_run
from taichi_gear.engine.launch import point_array, run_points
from taichi_gear.params import ModelParams, Numerics


def run(omega, F, eps, *, x0=1.0, v0=0.0, model_kw=None, **numerics_kw):
    """Run the points (broadcast ω, F, ε) and return (raw, classification, numerics)."""
    numerics = Numerics(**numerics_kw)
    base = ModelParams(omega=float(np.min(omega)), F=0.1, eps=0.25, **(model_kw or {}))
    points = point_array(omega, F, eps, x0, v0)
    raw = run_points(points, base, numerics, diagnostics=True)
    cls = classify_run(raw, points[:, 0], numerics)
    return raw, cls, numerics
