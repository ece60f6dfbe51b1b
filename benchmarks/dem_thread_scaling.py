"""Two threads against one on the DEM benchmark: alternating runs, medians and their ratio.

Why: one run of `rheo bench dem` varies by 1 to 5 % from the next on this machine (timer
stalls, the state of the caches and of the host), about as much as the margin of the
two-thread target (1.7 x). This runs the benchmark command itself, each run in a fresh
process, alternating one and two threads so that a drift of the machine hits both alike,
and prints every run, then the medians, their ratio and the ratio of each pair. Asserts
nothing.

    python benchmarks/dem_thread_scaling.py [--pairs 10] [--steps 20000] [--cohesion]
        [--settle-steps 2000] [--particles 2000] [--phi 0.75]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys


def bench_once(args: argparse.Namespace, threads: int) -> dict:
    """One `rheo bench dem --json` run in a new process; its JSON object."""
    command = [sys.executable, "-m", "protocols", "bench", "dem", "--json",
               "--particles", str(args.particles), "--phi", str(args.phi),
               "--steps", str(args.steps), "--settle-steps", str(args.settle_steps),
               "--threads", str(threads)]
    if args.cohesion:
        command.append("--cohesion")
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}): "
                         f"{done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=10)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--settle-steps", type=int, default=2000)
    parser.add_argument("--particles", type=int, default=2000)
    parser.add_argument("--phi", type=float, default=0.75)
    parser.add_argument("--cohesion", action="store_true")
    args = parser.parse_args()
    if args.pairs < 1:
        parser.error("--pairs must be at least 1")

    us: dict[int, list[float]] = {1: [], 2: []}
    rate: dict[int, list[float]] = {1: [], 2: []}
    for pair in range(args.pairs):
        for threads in (1, 2):
            result = bench_once(args, threads)
            us[threads].append(result["us_per_step"])
            rate[threads].append(result["particle_steps_per_s"])
            print(json.dumps({"pair": pair, "threads": threads,
                              "us_per_step": round(result["us_per_step"], 2),
                              "particle_steps_per_s": result["particle_steps_per_s"],
                              "jit_s": round(result["jit_s"], 3),
                              "max_overlap_frac": result["max_overlap_frac"],
                              "peak_rss_mb": round(result["peak_rss_mb"], 1),
                              "steal_s": result.get("steal_s"),
                              "load_average_1min": result["load_average_1min"]}),
                  flush=True)
    pair_ratios = [one / two for one, two in zip(us[1], us[2], strict=True)]
    median = {t: statistics.median(us[t]) for t in us}
    print(json.dumps({
        "pairs": args.pairs,
        "median_us_per_step": {str(t): round(m, 2) for t, m in median.items()},
        "us_per_step_range": {str(t): [round(min(v), 2), round(max(v), 2)]
                              for t, v in us.items()},
        "particle_steps_per_s_range": {str(t): [min(v), max(v)] for t, v in rate.items()},
        "ratio_of_medians": round(median[1] / median[2], 3),
        "median_pair_ratio": round(statistics.median(pair_ratios), 3),
        "pair_ratios": sorted(round(r, 3) for r in pair_ratios),
    }))


if __name__ == "__main__":
    main()
