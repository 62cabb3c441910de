"""Speed of the mechanism experiment's codes, each against a baseline measured in the same run.

    PYTHONPATH=src python benchmarks/bench_mechanism.py                  # all
    PYTHONPATH=src python benchmarks/bench_mechanism.py --only omp --side 1200
    PYTHONPATH=src python benchmarks/bench_mechanism.py --only lasso --side 600 --check 200

``omp`` and ``lasso``: the omp-x4 (k = 36) and lasso-x4 (alpha = 0.02) codes of a side x side
dead-leaves image (2844: 56169 code patches) against the minimum-norm sparse-x4 code of the same
image, timed in the same run (target: within 10x); then ``--check`` code patches (spread over the
image; 0: all) against scikit-learn's codes, one patch at a time (``orthogonal_mp_gram``,
``lars_path_gram`` as ``sparse_encode`` runs them), and scikit-learn's time per patch. OMP: the
largest difference of the codes, relative to each code's largest coefficient (target: 1e-10).
The lasso (SPAMS): the largest violation of the lasso's optimality conditions by ours and by
scikit-learn's LARS, which stops early on some patches (target for ours: 1e-9 alpha), and the
difference of the codes where scikit-learn's are optimal (target: 1e-10).
The floor of OMP, in flops per 12 x 12 code patch (p = 144 pixels, K = 576 atoms, k = 36):
the minimum-norm code is one GEMM row, ``2 p K`` = 0.17 Mflop. OMP with the Gram matrix
precomputed needs the same correlations ``D x`` (``2 p K``), then per step j = 1..k an argmax
over K, a correlation update ``G[:, S] gamma`` (``2 K j``) and Cholesky and triangular solves
(about ``3 j^2``): 1.0 Mflop in all, 6x the minimum-norm code, and in a sparse-times-dense
product (each patch its own atoms) rather than one GEMM. The batch OMP runs that product in
float32 (checked against its rounding bound), so its floor is about half that in time. The
lasso's LARS path takes a step per atom that enters or leaves (about 50 on camera patches, 150
on dead leaves), each with a correlation update ``2 K j`` over its active atoms and a solve with
the active atoms' Gram matrix, so its floor is several times OMP's: about ``K j^2`` summed over
the ~115 atoms a dead-leaves code ends with, some 50 to 80x the minimum-norm code. ``experiments``: ``mechanism`` and ``generalisation`` at quick scale from a
cold cache (target: under 5 minutes each), with ``partial-training`` at quick scale as the
baseline, each in a child process. ``mechanism`` computes one SVD per design matrix (one per unit).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings

import numpy as np
from child import run_child


def timed(call) -> tuple[float, float]:
    """Wall and CPU seconds of ``call()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return time.perf_counter() - wall, time.process_time() - cpu


def bench_code(name: str, side: int, check: int) -> None:
    """One of omp-x4 and lasso-x4 against the minimum-norm code, then its codes against scikit-learn's."""
    from natural_control.images import dead_leaves
    from natural_control.representations import LassoCode, OMPCode, SparseCode
    from natural_control.representations.base import code_patches

    gray = dead_leaves(side, 0)
    patches = (side // 12) ** 2
    code = OMPCode(4) if name == "omp" else LassoCode(4)
    label = f"omp-x4 (k={code.nonzeros})" if name == "omp" else f"lasso-x4 (alpha={code.alpha})"
    results = {}
    for what, rep in (("sparse-x4 (min-norm)", SparseCode(4)), (label, code)):
        getattr(rep, "_solver", rep.dictionary)(12)  # dictionary set-up is not timed
        results[what] = timed(lambda rep=rep: rep.transform_image(gray))
        wall, cpu = results[what]
        print(
            f"{what}: {wall:.2f} s wall, {cpu:.2f} s CPU, {1e6 * wall / patches:.1f} us per code patch "
            f"({patches} patches, side {side})",
            flush=True,
        )
    (base, base_cpu), (ours, ours_cpu) = results.values()
    print(f"{name} / min-norm: {ours / base:.1f}x wall, {ours_cpu / base_cpu:.1f}x CPU (target 10x)", flush=True)
    if name == "omp":
        k, atoms, pixels = code.nonzeros, 576, 144
        print(
            f"OMP flop floor {omp_flops(k, atoms, pixels) / 1e6:.2f} Mflop per patch against "
            f"{2 * pixels * atoms / 1e6:.2f} ({omp_flops(k, atoms, pixels) / (2 * pixels * atoms):.1f}x)",
            flush=True,
        )
    x = code_patches(gray, 12)
    if check:
        x = x[np.linspace(0, len(x) - 1, min(check, len(x))).astype(int)]
    ours_codes = code.encode(x)
    d, gram = code.dictionary(12), code.grams_[12]
    wall, cpu = timed(lambda: reference.append(scikit_learn(name, code, x, d, gram)))
    theirs = reference.pop()
    scale = np.maximum(np.abs(theirs).max(axis=1), np.finfo(float).tiny)
    difference = np.abs(ours_codes - theirs).max(axis=1) / scale
    support = ((ours_codes != 0) != (theirs != 0)).any(axis=1)
    sklearn = (
        f"scikit-learn: {1e3 * cpu / len(x):.2f} ms CPU per patch, so {cpu / len(x) * patches:.0f} s CPU for "
        f"the image ({cpu / len(x) * patches / ours_cpu:.1f}x the batch code's)"
    )
    if name == "omp":
        print(
            f"omp codes of {len(x)} code patches against scikit-learn's, patch by patch: largest relative "
            f"difference {difference.max():.1e} (target 1e-10), {support.sum()} with a different set of atoms; {sklearn}",
            flush=True,
        )
        return
    gap = {who: optimality_gap(x, d, codes, code.alpha) for who, codes in (("ours", ours_codes), ("theirs", theirs))}
    optimal = gap["theirs"] <= 1e-9 * code.alpha
    objective = lasso_objective(x, d, theirs, code.alpha) - lasso_objective(x, d, ours_codes, code.alpha)
    print(
        f"lasso codes of {len(x)} code patches: largest optimality gap (a correlation with the residual beyond "
        f"alpha = {code.alpha}) ours {gap['ours'].max():.1e} (target {1e-9 * code.alpha:.0e}), scikit-learn's LARS "
        f"{gap['theirs'].max():.1e}; scikit-learn's is not the minimiser on {(~optimal).sum()} patches "
        f"(objective higher by up to {objective.max():.1e}; ours never higher by more than {max(0.0, -objective.min()):.0e}); "
        f"where it is, the codes differ by {difference[optimal].max():.1e} relative (target 1e-10), "
        f"{support[optimal].sum()} with a different set of atoms; {sklearn}",
        flush=True,
    )


def lasso_objective(x: np.ndarray, d: np.ndarray, codes: np.ndarray, alpha: float) -> np.ndarray:
    return 0.5 * ((x - codes @ d) ** 2).sum(axis=1) + alpha * np.abs(codes).sum(axis=1)


def optimality_gap(x: np.ndarray, d: np.ndarray, codes: np.ndarray, alpha: float) -> np.ndarray:
    """Per code, the largest violation of the lasso's optimality conditions: an atom's correlation
    with the residual is ``alpha sign(a)`` where it is used, at most ``alpha`` in magnitude where not."""
    correlations = (x - codes @ d) @ d.T
    return np.where(codes != 0, np.abs(correlations - alpha * np.sign(codes)), np.abs(correlations) - alpha).max(axis=1)


reference: list[np.ndarray] = []


def scikit_learn(name: str, code, x: np.ndarray, d: np.ndarray, gram: np.ndarray) -> np.ndarray:
    """scikit-learn's codes of patches ``x``, one at a time."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import lars_path_gram, orthogonal_mp_gram

    cov = x @ d.T
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", ConvergenceWarning)
        if name == "omp":
            return np.array([orthogonal_mp_gram(gram, c, n_nonzero_coefs=code.nonzeros) for c in cov])
        alpha = code.alpha / 144
        return np.array(
            [
                lars_path_gram(
                    Xy=c, Gram=gram, n_samples=144, alpha_min=alpha, method="lasso", max_iter=2000, return_path=False
                )[2]
                for c in cov
            ]
        )


def omp_flops(k: int, atoms: int, pixels: int) -> int:
    """Flops of Gram-precomputed OMP for one patch: correlations, then per step an argmax, the
    correlation update and the Cholesky and triangular solves."""
    j = np.arange(1, k + 1)
    return int(2 * pixels * atoms + (atoms + 2 * atoms * j + 3 * j**2).sum())


def bench_experiments() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        env = {**os.environ, "NATURAL_CONTROL_CACHE": os.path.join(scratch, "cache")}
        for name in ("partial-training", "mechanism", "generalisation"):
            command = [
                sys.executable,
                "-m",
                "natural_control.cli",
                "run",
                name,
                "--scale",
                "quick",
                "--no-progress",
                "--out",
                os.path.join(scratch, "out"),
            ]
            wall, cpu = time.perf_counter(), os.times()
            run_child(command, env=env, capture_output=True, text=True)
            after = os.times()
            seconds = time.perf_counter() - wall
            child_cpu = after.children_user + after.children_system - cpu.children_user - cpu.children_system
            target = "baseline" if name == "partial-training" else f"{seconds / 300:.2f} of the 5-minute target"
            print(
                f"{name} --scale quick (cold cache): {seconds:.1f} s wall, {child_cpu:.1f} s CPU ({target}); "
                f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=2844)
    parser.add_argument("--only", choices=("omp", "lasso", "experiments"))
    parser.add_argument(
        "--check",
        type=int,
        default=None,
        help="code patches checked against scikit-learn (0: all; 2000 omp, 300 lasso)",
    )
    a = parser.parse_args()
    for name, default in (("omp", 2000), ("lasso", 300)):
        if a.only in (None, name):
            bench_code(name, a.side, default if a.check is None else a.check)
    if a.only in (None, "experiments"):
        bench_experiments()


if __name__ == "__main__":
    main()
