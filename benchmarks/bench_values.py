"""Solver time of `natural-control values` at paper scale (R=42, N=200: 21675 states).

Prints the solver seconds (dynamic programming plus greedy policy evaluation, the work the
`values` command times) and states x periods per second, best of several repeats.
Run: python benchmarks/bench_values.py
"""

import time

from natural_control.model.solvers import dynamic_programming, evaluate_policy, greedy_controls
from natural_control.model.task import TrackingTask

RADIUS, HORIZON, P, REPEATS = 42, 200, 0.4, 5


def solve() -> float:
    task = TrackingTask(RADIUS, P)
    started = time.perf_counter()
    dynamic_programming(task, HORIZON)
    evaluate_policy(task, greedy_controls(task), HORIZON)
    return time.perf_counter() - started


if __name__ == "__main__":
    times = sorted(solve() for _ in range(REPEATS))
    n = TrackingTask(RADIUS, P).n_states
    print(f"values R={RADIUS} N={HORIZON} ({n} states): best {times[0]:.3f} s, median {times[len(times) // 2]:.3f} s")
    print(f"states x periods per second (DP + greedy evaluation): {n * HORIZON / times[0]:.3g}")
