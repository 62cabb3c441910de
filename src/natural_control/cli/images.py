"""The ``represent`` and ``images`` sub-commands, and the shared ``--images SRC`` option."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..infra.errors import InputError, echo
from ..infra.files import replace, reserved_memmap, temporary_path, writable_path
from ..infra.resources import Needs, without_refusals
from ..reporting.results import write_manifest
from .options import add_force_argument


def add_images_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--images SRC`` (default ``builtin``) to a sub-command."""
    parser.add_argument(
        "--images",
        default="builtin",
        metavar="SRC",
        help="image file or folder, builtin, builtin:NAME or dead-leaves:SIDE[:SEED] (default: builtin)",
    )


REPRESENT_HELP = "write the design matrix of a representation as .npy"
IMAGES_HELP = "list what an image source holds"


def add_represent_arguments(p: argparse.ArgumentParser) -> None:
    """``represent``: write the design matrix (one row per state, in state order) as ``.npy``."""
    from ..representations import EXTRACTIONS, REPRESENTATIONS  # the representations import scikit-learn

    p.description = "Write the design matrix (one row per state, in state order) as a .npy file."
    add_images_argument(p)
    p.add_argument(
        "--representation",
        required=True,
        metavar="NAME",
        help=f"{', '.join(REPRESENTATIONS)}, an installed plug-in's name, or module:attribute for a code of your own "
        "(a class or factory on PYTHONPATH); 'natural-control representations' lists them",
    )
    p.add_argument(
        "--extraction", default="mosaic", choices=EXTRACTIONS, help="mosaic (the paper's, default) or aligned"
    )
    p.add_argument("--patch", type=int, default=19, help="state patch side A in pixels (default 19)")
    p.add_argument("--states", type=int, required=True, metavar="N", help="number of states")
    p.add_argument("--seed", type=int, default=0, help="seed of the Gabor dictionary or random projection (default 0)")
    p.add_argument(
        "--nonzeros", type=int, default=None, metavar="K", help="omp-x*: atoms per 12x12 code patch (default 36)"
    )
    p.add_argument(
        "--lasso-penalty",
        type=float,
        default=None,
        help="lasso-x*: the L1 penalty, scikit-learn's alpha (default 0.02)",
    )
    p.add_argument("--dtype", default="float64", choices=("float64", "float32"))
    p.add_argument(
        "--cache-dir", default=None, help="cache folder (default: $NATURAL_CONTROL_CACHE or the user cache folder)"
    )
    p.add_argument("--no-cache", action="store_true", help="compute without the disk cache")
    p.add_argument("--out", required=True, metavar="FILE.npy", help="output file")
    add_force_argument(p)
    p.set_defaults(func=run_represent)


def add_images_arguments(p: argparse.ArgumentParser) -> None:
    """``images [SRC]``: list a source's images, sizes, patch cells and largest state counts."""
    p.description = "List a source's images, their sizes, patch cells and the largest state count per patch size."
    p.add_argument("source", nargs="?", default=None, metavar="SRC", help="image source (default: builtin)")
    add_images_argument(p)
    p.add_argument(
        "--patch", type=int, nargs="+", default=[19, 20], metavar="A", help="patch sides to report (default 19 20)"
    )
    p.set_defaults(func=run_images)


def run_represent(args: argparse.Namespace) -> int:
    """Handler of ``represent``: the matrix is written straight into the output file."""
    from ..images import load_source
    from ..infra.cache import Cache
    from ..representations import design_matrix, design_needs, get_representation
    from ..representations.sparsity import sparsity

    if Path(args.out).suffix != ".npy":
        raise InputError(f"--out must name a .npy file, not {echo(args.out)}.")
    out = writable_path(args.out)
    manifest = writable_path(out.with_suffix(".json"))
    given = {
        k: v
        for k, v in (("nonzeros", getattr(args, "nonzeros", None)), ("alpha", getattr(args, "lasso_penalty", None)))
        if v is not None
    }
    rep = get_representation(args.representation, random_state=args.seed, **given)
    getattr(rep, "check", lambda: None)()  # bad parameters: one line before any work
    cache = None if args.no_cache else Cache(args.cache_dir)
    if cache is not None:
        cache.prepare()
    with without_refusals(args.force):  # the sizes and the memory and disk they need, before opening the file
        source = load_source(args.images)
        shape = (args.states, (rep.scale * args.patch) ** 2)
        matrix_bytes = Needs(disk={out.parent: shape[0] * shape[1] * np.dtype(args.dtype).itemsize})
        options = {"patch": args.patch, "extraction": args.extraction, "dtype": args.dtype, "cache": cache}
        (design_needs(source, rep, args.states, **options, allocate=False) + matrix_bytes).check(
            f"represent with {args.states} states"
        )
    tmp = temporary_path(out)
    try:
        matrix = reserved_memmap(tmp, args.dtype, shape)
        with without_refusals():  # checked above, as a whole
            design_matrix(source, rep, args.states, **options, out=matrix)
        matrix.flush()
        del matrix
        replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    settings = {
        key: getattr(args, key)
        for key in ("images", "representation", "extraction", "patch", "states", "seed", "dtype")
    }
    write_manifest(
        manifest,
        command="represent",
        settings=settings,
        images=[image.name for image in source.images],
        shape=list(shape),
        files=[out.name],
        params=rep.get_params() if callable(getattr(rep, "get_params", None)) else {},
        sparsity=sparsity(np.load(out, mmap_mode="r")),
    )
    print(
        f"wrote {out}: {shape[0]} states x {shape[1]} features ({args.representation}, {args.extraction}, {args.dtype})"
    )
    return 0


def run_images(args: argparse.Namespace) -> int:
    """Handler of ``images``: one line per image, then the source's totals."""
    from ..images import MAX_PIXELS_VARIABLE, load_source, max_pixels

    spec = args.source if args.source is not None else args.images
    source = load_source(spec)
    for a in args.patch:
        if a < 1:
            raise InputError(f"--patch must be positive, not {echo(a)}.")
    header = ["image", "height x width", "used side", *(f"cells@{a}" for a in args.patch)]
    rows = [
        [
            im.name,
            f"{im.original_size[0]} x {im.original_size[1]}",
            str(im.usable_side),
            *(str(im.grid(a) ** 2) for a in args.patch),
        ]
        for im in source.images
    ]
    widths = [max(len(row[k]) for row in [header, *rows]) for k in range(len(header))]
    print(f"source {source.name}: {len(source.images)} image(s)")
    for row in [header, *rows]:  # columns as wide as their longest entry, so that none runs into the next
        print(
            "  ".join(
                cell.ljust(width) if k == 0 else cell.rjust(width) for k, (cell, width) in enumerate(zip(row, widths))
            )
        )
    limit = max_pixels()
    for im in source.images:
        pixels = im.original_size[0] * im.original_size[1]
        if pixels > limit:
            print(
                f"note: {im.name} has {pixels:,} pixels, more than the limit of {limit:,} that image files are held "
                f"to ({MAX_PIXELS_VARIABLE}); a run that draws it is refused with its memory estimate"
            )
    for a in args.patch:
        print(f"largest state count with {a} x {a} patches: {source.capacity(a)}")
    return 0
