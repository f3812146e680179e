"""Latency summaries of the nodes and the demo, kept free of torch so that importing them stays cheap."""
from __future__ import annotations

import numpy as np


def latency_percentiles(name: str, seconds) -> dict:
    """``{name}_p50_ms`` and ``{name}_p95_ms`` of latencies given in seconds (None without any)."""
    ms = np.asarray(seconds, dtype=float) * 1000
    return {f"{name}_p{q}_ms": float(np.percentile(ms, q)) if len(ms) else None for q in (50, 95)}
