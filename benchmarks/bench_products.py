"""How close the structured operator's products come to the memory floor: each product's time
against the time this machine needs just to read the arrays it must read, measured in the same run.

A product ``Phi X`` (or ``Phi^T Y``) must at least read the tiles' inputs in its layout and the
code matrix's spectrum once (``StructuredDesign.codes``): those bytes over the bandwidth of a
STREAM-like copy (``numpy.copyto`` of an array far larger than the caches, which reads and
writes each byte once) is the floor. Printed per case: bytes read, the floor, the product's best
time and their ratio, for one column and for ``--columns`` columns in lockstep (one call, as
``lsqr_many`` makes it), per column. Issue 36 asks for this ratio at x16 and x64.
Run: ``PYTHONPATH=src python benchmarks/bench_products.py [--source dead-leaves:2844]
[--cases sparse-x16:5547,sparse-x64:21675] [--columns 4] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from natural_control.images import load_source
from natural_control.infra.limits import blas_threads_now
from natural_control.representations import design_operator
from natural_control.representations.structured import products

COPY_BYTES = 1 << 29
"""Size of the arrays the bandwidth copy moves (512 MiB: far past any cache)."""


def bandwidth(repeats: int) -> float:
    """Bytes per second of the best of ``repeats`` copies: each byte read once and written once."""
    a, b = np.ones(COPY_BYTES // 8), np.empty(COPY_BYTES // 8)
    best = min(timed(lambda: np.copyto(b, a)) for _ in range(repeats))
    return 2 * COPY_BYTES / best


def timed(call) -> float:
    """Seconds ``call()`` takes."""
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def must_read(operator, transposed: bool) -> int:
    """Bytes one product reads at the least: its layout of the tiles' inputs and the spectra."""
    layout = 1 if transposed else 2  # (classes, tiles, K) for Phi^T Y; (classes, K, tiles) for Phi X
    return sum(code[0].nbytes + code[layout].nbytes for code in operator.codes)


def bench(source, name: str, states: int, columns: int, repeats: int, rate: float) -> None:
    operator = design_operator(source, name, states, operator="structured")
    rng = np.random.default_rng(0)
    print(f"{name}, {states} states x {operator.shape[1]} features, {operator.workers} threads:")
    for transposed, size, words in ((False, operator.shape[1], "Phi X  "), (True, operator.shape[0], "Phi^T Y")):
        floor = must_read(operator, transposed) / rate
        for k in (1, columns):
            block = rng.standard_normal((size, k))
            call = lambda block=block, transposed=transposed: products([operator], [block], transposed)  # noqa: E731
            best = min(timed(call) for _ in range(repeats))
            print(
                f"  {words} {k} column{'s' * (k > 1)}: reads {must_read(operator, transposed) / 1e6:6.1f} MB, "
                f"floor {floor * 1e3:7.2f} ms, took {best * 1e3:8.2f} ms ({best / k * 1e3:7.2f} ms a column), "
                f"{best / floor:5.1f}x the floor"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", default="dead-leaves:2844")
    parser.add_argument("--cases", default="sparse-x16:5547,sparse-x64:21675", help="REPRESENTATION:STATES, ...")
    parser.add_argument("--columns", type=int, default=4, help="columns of the lockstep product")
    parser.add_argument("--repeats", type=int, default=5, help="timings kept: the best of these")
    args = parser.parse_args()
    rate = bandwidth(args.repeats)
    print(f"memory bandwidth (copy of {COPY_BYTES >> 20} MiB, best of {args.repeats}): {rate / 1e9:.2f} GB/s")
    print(f"BLAS and FFT threads: {blas_threads_now()}")
    source = load_source(args.source)
    for case in args.cases.split(","):
        name, states = case.split(":")
        bench(source, name, int(states), args.columns, args.repeats, rate)


if __name__ == "__main__":
    main()
