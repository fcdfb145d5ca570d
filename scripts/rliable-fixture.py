#!/usr/bin/env python3
"""Writes fixtures/rliable/aggregate.json: rliable's IQM, median and probability of improvement,
with its stratified-bootstrap 95% intervals, on fixed score matrices. The Rust estimators
(benchmark/src/report/aggregate.rs) are tested against it. Run once with rliable installed:
    python3 -m venv /tmp/rlv && /tmp/rlv/bin/pip install rliable==1.2.0 "pandas<3"
    /tmp/rlv/bin/python scripts/rliable-fixture.py
"""
import json
import os

import numpy as np
from rliable import library as rly
from rliable import metrics

REPS = 50000
rng = np.random.default_rng(20261217)
cases = [
    ("3 seeds x 10 tasks, returns", rng.normal(-8, 2, (3, 10)), rng.normal(-10, 3, (3, 10))),
    ("5 seeds x 4 tasks, with ties", np.round(rng.normal(0, 1, (5, 4)), 1), np.round(rng.normal(0.2, 1, (4, 4)), 1)),
    ("10 seeds x 2 tasks, skewed", rng.exponential(1.0, (10, 2)), rng.exponential(0.8, (10, 2))),
]
out = []
for name, x, y in cases:
    np.random.seed(0)
    _, iqm_ci = rly.get_interval_estimates({"x": x}, metrics.aggregate_iqm, reps=REPS)
    _, med_ci = rly.get_interval_estimates({"x": x}, metrics.aggregate_median, reps=REPS)
    _, poi_ci = rly.get_interval_estimates({"xy": (x, y)}, metrics.probability_of_improvement, reps=REPS)
    out.append({
        "name": name, "reps": REPS, "x": x.tolist(), "y": y.tolist(),
        "iqm": float(metrics.aggregate_iqm(x)), "median": float(metrics.aggregate_median(x)),
        "poi": float(metrics.probability_of_improvement(x, y)),
        "iqm_ci": np.ravel(iqm_ci["x"]).tolist(), "median_ci": np.ravel(med_ci["x"]).tolist(),
        "poi_ci": np.ravel(poi_ci["xy"]).tolist(),
    })
path = os.path.join(os.path.dirname(__file__), "..", "fixtures", "rliable", "aggregate.json")
with open(path, "w") as f:
    json.dump(out, f, indent=1)
print("wrote", os.path.normpath(path))
