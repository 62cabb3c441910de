"""What several experiments share: the fitted network (``fitted``), Table 1's storage trials
(``storage``), the settings with one meaning everywhere (``settings``), the task's checks and a
unit's cost (``task``) and the curves over the horizon (``horizons``)."""
