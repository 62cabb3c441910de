"""Speed and memory of sparse-x64 at paper scale (2844 x 2844 image, 22752 x 22752 codes).

Each measurement runs in a fresh process so its peak resident memory (ru_maxrss) is its own:

    PYTHONPATH=src python benchmarks/bench_sparse_x64.py            # all, side 2844
    PYTHONPATH=src python benchmarks/bench_sparse_x64.py --side 1200 --only transform

``transform``: SparseCode(64).transform_image into an in-memory array (float64 and float32).
``represent``: the ``represent`` command for 21675 states, with a fresh disk cache: builds the
cached representation image through a memory map, then fills the output ``.npy`` from it.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time

from child import run_child

GIB = 2**30


def _child(task: str, side: int, dtype: str, work: str) -> dict:
    import numpy as np

    from natural_control.images import dead_leaves

    t = time.perf_counter()
    gray = dead_leaves(side, 0)
    made = time.perf_counter() - t
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    if task == "transform":
        from natural_control.representations import SparseCode

        rep = SparseCode(64)
        rep._solver(12)  # the dictionary and its pseudo-inverse: once, about a second
        t = time.perf_counter()
        out = np.empty((8 * side, 8 * side), dtype=dtype)
        rep.transform_image(gray, out=out)
        seconds = time.perf_counter() - t
        size = out.nbytes / GIB
    else:
        from PIL import Image

        from natural_control.cli import images as cli_images

        path = f"{work}/dl.png"
        Image.fromarray(np.round(gray * 65535).astype(np.uint16)).save(path)
        n = min(21675, (side // 19) ** 2)
        args = argparse.Namespace(
            images=path,
            representation="sparse-x64",
            extraction="mosaic",
            patch=19,
            states=n,
            seed=0,
            dtype=dtype,
            cache_dir=f"{work}/cache",
            no_cache=False,
            out=f"{work}/x.npy",
        )
        t = time.perf_counter()
        cli_images.run_represent(args)
        seconds = time.perf_counter() - t
        size = (8 * (side - side % 12)) ** 2 * np.dtype(dtype).itemsize / GIB
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    return {
        "task": task,
        "side": side,
        "dtype": dtype,
        "seconds": round(seconds, 2),
        "dead_leaves_s": round(made, 2),
        "representation_GiB": round(size, 3),
        "peak_rss_GiB": round(peak, 3),
        "rss_before_GiB": round(base, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=2844)
    parser.add_argument("--only", choices=("transform", "represent"))
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    a = parser.parse_args()
    if a.child:
        task, side, dtype, work = a.child
        print(json.dumps(_child(task, int(side), dtype, work)))
        return
    runs = [("transform", "float64"), ("transform", "float32"), ("represent", "float32"), ("represent", "float64")]
    for task, dtype in runs:
        if a.only and task != a.only:
            continue
        with tempfile.TemporaryDirectory(dir=".") as work:
            done = run_child(
                [sys.executable, __file__, "--child", task, str(a.side), dtype, work], capture_output=True, text=True
            )
        print(done.stdout.strip().splitlines()[-1], flush=True)


if __name__ == "__main__":
    main()
