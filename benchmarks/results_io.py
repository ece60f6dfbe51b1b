"""One way to write a benchmark's figures to benchmarks/results/ (command, date, machine
check, figures, note), so that results_table.py can read every file alike."""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def reference_seconds() -> float:
    """Best of three of one fixed single-threaded workload (sorting 10^6 seeded floats): two
    files' figures compare across hosts or days only as far as this figure agrees (a shared
    host's speed changes by a factor of 2 from one day to the next)."""
    import time

    import numpy as np

    values = np.random.default_rng(0).random(1_000_000)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        np.sort(values)
        best = min(best, time.perf_counter() - start)
    return best


def machine() -> dict:
    """What the figures depend on besides the code."""
    return {"cpus": os.cpu_count(), "python": platform.python_version(),
            "machine": platform.machine(), "load_average": list(os.getloadavg()),
            "reference_sort_s": reference_seconds()}


def save_result(name: str, figures: dict, note: str, command: str | None = None) -> Path:
    """Write ``<UTC stamp>-<name>.json``; ``command`` defaults to this script's command line."""
    now = datetime.now(UTC)
    if command is None:
        command = " ".join(["python", f"benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{now:%Y%m%dT%H%M%SZ}-{name}.json"
    path.write_text(json.dumps({"command": command, "date": now.isoformat(timespec="seconds"),
                                "machine": machine(), "figures": figures, "note": note},
                               indent=2) + "\n", encoding="utf-8")
    return path
