"""natural-control: optimal control with natural images (Loxley's tracking benchmark)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("natural-control")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

from .env import register as _register_env

_register_env()  # gymnasium.make("natural_control/Tracking-v0", ...) works once the package is imported
