"""Plain-Python transcriptions of SPEC section 1, state by state: slow, but independent of
the vectorised package code, so tests can compare the two."""

from __future__ import annotations

import math

MOVES = [(0, 1), (0, 0), (1, 1)]
CONTROLS = [(1, 0), (0, 1), (0, 0)]


def chain(p):
    return {0: {0: p, 1: 1 - p}, 1: {2: 1.0}, 2: {0: 1.0}}


def states(radius):
    return [((ax, ay), m) for ax in range(-radius, radius + 1) for ay in range(-radius, radius + 1) for m in range(3)]


def index(radius, a, m):
    side = 2 * radius + 1
    return ((a[0] + radius) * side + a[1] + radius) * 3 + m


def successors(radius, p, a, m, u):
    """(probability, next index or None if outside D) in T order, existing transitions only."""
    out = []
    for m2, prob in sorted(chain(p)[m].items()):
        if prob <= 1e-10:
            continue
        a2 = (a[0] + CONTROLS[u][0] - MOVES[m2][0], a[1] + CONTROLS[u][1] - MOVES[m2][1])
        inside = max(abs(a2[0]), abs(a2[1])) <= radius
        out.append((prob, index(radius, a2, m2) if inside else None))
    return out


def q_value(radius, p, boundary, a, m, u, values):
    total = 0.0
    for prob, j in successors(radius, p, a, m, u):
        if j is None:
            if boundary == "constrained":
                return math.inf
            total = 1e6
        else:
            total += prob * values[j]
    return total


def dynamic_programming(radius, p, horizon, boundary="reference"):
    values = [0.0] * len(states(radius))
    controls = []
    for _ in range(horizon):
        new, chosen = [], []
        for a, m in states(radius):
            qs = [q_value(radius, p, boundary, a, m, u, values) for u in range(3)]
            best = min(qs)
            chosen.append(qs.index(best) if best < math.inf else -1)
            new.append(a[0] ** 2 + a[1] ** 2 + best)
        values = new
        controls.insert(0, chosen)
    return values, controls


def evaluate(radius, p, horizon, table, boundary="reference"):
    """table[k][i]: control index at period k and state i."""
    values = [0.0] * len(states(radius))
    for k in range(horizon - 1, -1, -1):
        new = []
        for i, (a, m) in enumerate(states(radius)):
            u = table[k][i]
            if u < 0:
                new.append(math.inf)
                continue
            total = 0.0
            for prob, j in successors(radius, p, a, m, u):
                if j is None:
                    total += math.inf if boundary == "constrained" else 0.0
                else:
                    total += prob * values[j]
            new.append(a[0] ** 2 + a[1] ** 2 + total)
        values = new
    return values


def value_curve(radius, p, horizon, boundary="reference"):
    """Optimal values of the 1-, 2-, ..., horizon-period problems: item h-1 is the h-period one."""
    values, curve = [0.0] * len(states(radius)), []
    for _ in range(horizon):
        values = [
            a[0] ** 2 + a[1] ** 2 + min(q_value(radius, p, boundary, a, m, u, values) for u in range(3))
            for a, m in states(radius)
        ]
        curve.append(values)
    return curve


def greedy_path_cost(radius, a, m, horizon):
    """p = 0 only (the target chain is then deterministic: r -> s -> d -> r): follow the greedy
    tracker step by step and add up |a|^2; a step outside D ends the sum (it adds nothing)."""
    following = {0: 1, 1: 2, 2: 0}
    total = 0
    for _ in range(horizon):
        if max(abs(a[0]), abs(a[1])) > radius:
            break
        total += a[0] ** 2 + a[1] ** 2
        m = following[m]
        nxt = [(a[0] + u[0] - MOVES[m][0], a[1] + u[1] - MOVES[m][1]) for u in CONTROLS]
        costs = [x * x + y * y for x, y in nxt]
        a = nxt[costs.index(min(costs))]
    return total


def greedy_controls(radius, p):
    """The greedy control of every state: the least expected next-period |a|^2, D ignored, ties
    to the first control."""
    table = []
    for a, m in states(radius):
        scores = [
            sum(
                prob * ((a[0] + du - MOVES[m2][0]) ** 2 + (a[1] + dv - MOVES[m2][1]) ** 2)
                for m2, prob in chain(p)[m].items()
            )
            for du, dv in CONTROLS
        ]
        table.append(scores.index(min(scores)))
    return table
