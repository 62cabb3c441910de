"""The one exception type for bad user input: the CLI prints its message and exits 2."""


class InputError(ValueError):
    """Bad input, with a one-sentence message saying what was wrong and what would be right."""
