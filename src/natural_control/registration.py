"""Registration of ``natural_control/Tracking-v0`` with Gymnasium, without importing Gymnasium.

Gymnasium 1.x has no plugin entry points: an environment id is known once ``gymnasium.register``
has run. Importing Gymnasium costs about as much as NumPy, so ``import natural_control`` does
not import it: if Gymnasium is imported already the id is registered at once, otherwise a
one-shot import hook registers it as soon as Gymnasium has been imported. Either way
``gymnasium.make("natural_control/Tracking-v0")`` works after ``import natural_control``, and
the command line never pays for Gymnasium.
"""

from __future__ import annotations

import sys
from importlib.machinery import ModuleSpec

ENV_ID = "natural_control/Tracking-v0"
ENTRY_POINT = "natural_control.env:TrackingEnv"


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (importing it) unless it is registered already."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)


class _RegisterAfterImport:
    """A finder (``sys.meta_path``) that finds ``gymnasium`` once, through the other finders, and
    registers :data:`ENV_ID` when its module has run. (Not an ``importlib.abc.MetaPathFinder``:
    importing importlib.abc costs a third of NumPy's import.)"""

    def find_spec(self, name: str, path=None, target=None) -> ModuleSpec | None:
        if name != "gymnasium":
            return None
        import importlib.util

        sys.meta_path.remove(self)  # one shot; and find_spec below must not find this finder
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            exec_module = spec.loader.exec_module

            def exec_and_register(module) -> None:
                exec_module(module)
                register()

            spec.loader.exec_module = exec_and_register  # type: ignore[method-assign]
        return spec


def register_when_imported() -> None:
    """Register :data:`ENV_ID` now if Gymnasium is imported, else as soon as it is."""
    if "gymnasium" in sys.modules:
        register()
    elif not any(isinstance(finder, _RegisterAfterImport) for finder in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterImport())
