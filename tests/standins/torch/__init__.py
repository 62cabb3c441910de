"""A stand-in for PyTorch: only what deep-baseline calls."""


def set_num_threads(count: int) -> None:
    if not isinstance(count, int) or count < 1:
        raise ValueError(f"set_num_threads expects a positive integer, got {count!r}")
