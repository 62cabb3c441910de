"""The model: the tracking task as a controllable Markov chain and its exact solvers (dynamic
programming, policy evaluation, the greedy policy).
"""
