"""natural-control: optimal control with natural images (Loxley's tracking benchmark)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("natural-control")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
