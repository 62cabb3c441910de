"""The engine that runs experiments: the typed contract an experiment declares (``contract``), its
settings schema (``schema``, ``kinds``, ``compound``), the registry of experiments (``registry``),
running units with checkpoints (``runner``, ``units``, ``checkpoints``), where units run
(``executors``), what they cost (``catalog`` with ``measured.json``) and the whole paper as one
call (``reproduce``).

It knows no experiment by its code: it finds each by name through ``registry``.
"""
