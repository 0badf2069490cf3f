"""What a gear engineer reads of a point's motion, from the kernel's engineering sums
(contract.KERNEL_BUFFERS: ``state_time``, ``impacts``, ``impact_speed``, ``dte_moments``,
``mesh_force_range``) over the recorded window:

* the extremes of the dynamic mesh force F_m (MODEL.md §2) and the **dynamic factor**
  F_m,max / F (F: the mean load);
* the **share of time in each meshing state** (MODEL.md §3);
* the **largest back-side impact speed** (|v| where the teeth enter back-side contact at
  a contact event) and the **impacts per mesh period**;
* the **RMS of the dynamic transmission error** x − x̄.

Each is NaN where the point diverged; the impact speed also where there was no impact.
"""

from __future__ import annotations

import numpy as np

from taichi_gear.conventions import KIND_DIVERGED
from taichi_gear.engine.contract import DTE_FIRST, DTE_SECOND, F_GREATEST, F_LEAST


def engineering_fields(raw, omega: np.ndarray, load: np.ndarray, kind: np.ndarray) -> dict:
    """The engineering point fields (point_fields.ENGINEERING_FIELDS) of P points from their
    records ``raw`` (a RawRun, or any object with the engineering buffers as attributes),
    meshing frequencies ω, loads F and kinds (P,)."""
    window = np.sum(raw.state_time, axis=1)                      # the recorded time
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = raw.dte_moments[:, DTE_FIRST] / window
        variance = raw.dte_moments[:, DTE_SECOND] / window - mean * mean
        fields = {
            "fm_min": np.array(raw.mesh_force_range[:, F_LEAST], dtype=np.float64),
            "fm_max": np.array(raw.mesh_force_range[:, F_GREATEST], dtype=np.float64),
            "dynamic_factor": raw.mesh_force_range[:, F_GREATEST] / np.asarray(load),
            "state_share": raw.state_time / window[:, None],
            "impact_speed": np.where(raw.impacts > 0, raw.impact_speed, np.nan),
            "impact_rate": raw.impacts * (2.0 * np.pi / np.asarray(omega)) / window,
            "dte_rms": np.sqrt(np.maximum(variance, 0.0)),
        }
    gone = (np.asarray(kind) == KIND_DIVERGED) | ~(window > 0.0)
    for value in fields.values():
        value[gone] = np.nan
    return fields
