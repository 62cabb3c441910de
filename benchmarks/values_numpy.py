"""A plain NumPy script that writes what ``natural-control values`` writes (the baseline of bench_startup.py).

Backward induction with the reference leaving-D rules of SPEC section 1, then policy
evaluation of the greedy policy; one CSV row per state in state order, integral values as
integers. Only NumPy and the standard library, no package code.
Run: python benchmarks/values_numpy.py RADIUS HORIZON P OUT.csv
"""

import csv
import sys

import numpy as np

radius, horizon, p, out = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
moves = np.array([(0, 1), (0, 0), (1, 1)])  # target moves r, s, d
controls = np.array([(1, 0), (0, 1), (0, 0)])
chain = np.array([[p, 1.0 - p, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # r->r p, r->s 1-p, s->d, d->r

side = 2 * radius + 1
r = np.arange(-radius, radius + 1)
a = np.repeat(np.column_stack([np.repeat(r, side), np.tile(r, side)]), 3, axis=0)  # positions in lexicographic order
move = np.tile(np.arange(3), side * side)  # each position with the moves in order
prob = chain[move]  # p(b2 | b), (n, 3)
cost = (a**2).sum(axis=1).astype(float)

nxt = a[:, None, None, :] + controls[None, :, None, :] - moves[None, None, :, :]  # (n, u, b2, 2)
inside = (np.abs(nxt) <= radius).all(axis=-1)
succ = np.where(inside, ((nxt[..., 0] + radius) * side + nxt[..., 1] + radius) * 3 + np.arange(3), 0)
exists = prob > 1e-10
weight = np.where(exists, prob, 0.0)[:, None, :].repeat(3, axis=1)  # (n, u, b2)
leaves = exists[:, None, :] & ~inside

per_move = [tuple(np.ascontiguousarray(x[:, :, b2]) for x in (succ, weight, leaves)) for b2 in range(3)]  # (n, u) each
optimal = np.zeros(len(a))
for _ in range(horizon):  # a successor outside D replaces the running sum by 1e6
    total = np.zeros((len(a), 3))
    for index, w, leave in per_move:
        total = np.where(leave, 1e6, total + w * optimal[index])
    optimal = cost + total.min(axis=1)

greedy_scores = (prob[:, None, :] * (nxt**2).sum(axis=-1)).sum(axis=2)  # E|a + u - b2|^2, D ignored
chosen = np.arange(len(a)), greedy_scores.argmin(axis=1)
greedy = np.zeros(len(a))
for _ in range(horizon):  # a successor outside D adds nothing
    total = np.zeros(len(a))
    for b2 in range(3):
        w = np.where(leaves[(*chosen, b2)], 0.0, weight[(*chosen, b2)])
        total = total + w * greedy[succ[(*chosen, b2)]]
    greedy = cost + total


def cell(value):
    return str(int(value)) if value.is_integer() and abs(value) < 1e16 else value


with open(out, "w", newline="") as file:
    writer = csv.writer(file)
    writer.writerow(["ax", "ay", "bx", "by", "optimal", "greedy"])
    b = moves[move]
    writer.writerows(
        zip(
            a[:, 0].tolist(),
            a[:, 1].tolist(),
            b[:, 0].tolist(),
            b[:, 1].tolist(),
            map(cell, optimal.tolist()),
            map(cell, greedy.tolist()),
        )
    )
