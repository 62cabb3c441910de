"""What several experiments share: the fitted network (``fitted``), Table 1's storage trials
(``storage``), the settings with one meaning everywhere (``settings``), the task's checks, the
exact solvers' needs and a unit's cost (``task``), a unit's memory and disk from its steps
(``needs``) and the curves over the horizon (``horizons``).
"""
