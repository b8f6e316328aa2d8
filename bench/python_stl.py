"""`Formula.robustness(truncate=True)` through Python on formula (a) at N = 1e5: the best of 30
calls, to set beside the criterion bench `robustness/a/100000`
(`cargo bench -p stl --bench robustness -- robustness/a/100000`) run in the same minute.

    .venv/bin/python bench/python_stl.py
"""

from __future__ import annotations

import time

import numpy as np
import pyshield

formula = pyshield.parse("G[0,210] F[0,90] (x <= 1 | y >= 2)")
n = 100_000
rng = np.random.default_rng(0)
signals = {"x": rng.normal(size=n), "y": rng.normal(size=n)}
formula.robustness(signals, truncate=True)
best = float("inf")
for _ in range(30):
    start = time.perf_counter()
    formula.robustness(signals, truncate=True)
    best = min(best, time.perf_counter() - start)
print(f"Formula.robustness(truncate=True), formula (a), N = 1e5: {best * 1e3:.3f} ms (best of 30)")
