"""The scorecard of one code (``natural-control scorecard``): the paper's protocol for it, beside
reference codes measured in the same run.

For the code under test and each reference code (by default the paper's codes at the scale), on
one image source, the scorecard runs these parts, each an experiment run by the runner into
``DIR/<experiment>/<code>/`` (so that a rerun, or a scorecard of another code into the same
folder, finds the parts with the same settings up to date and reuses them, the reference codes'
among them, and an interrupted part resumes from its checkpoint):

- ``capacity``: the largest state count the code stores (LSQR's relative residual <= 1e-6,
  N = 1, p = 0) and the mean iterations there (Table 1's semantics), and the iterations at
  each of Table 1's counts in the sweep; where the capacity experiment judges stored by more
  than the paper's criterion, each criterion gets its columns;
- ``tracking-cost``: fitted value iteration at Figure 7's settings at the largest count stored
  (whether its policy is optimal from the paper's start) and at the next count of the sweep (its
  cost from that start over the optimal one, and over every feasible start the share where it is
  optimal and its median and worst ratio to the optimal cost);
- ``mechanism``: numerical rank and condition number of the design matrix at two counts, for
  mosaic and (where the code has ``transform_patches``) aligned extraction;
- ``partial-training``: Figure 9's 78% training set: the share of the greedy-suboptimal starts,
  and of all feasible starts, from which the fitted policy is optimal;
- ``generalisation``: the share of untrained feasible starts from which it is optimal;
- ``code-cost``: the time and traced peak memory of one ``transform_image``.

It writes ``scorecard.csv`` (one row per code, the codes under test first), ``scorecard.png``
(iterations against states per code: the capacity curves), ``scorecard.json`` (the manifest:
settings, versions, images, each part's folder and settings, what each column means) and
``scorecard.html``, the one-page card. Every setting, code and output is checked before the
first part runs (``prepare``); ``run_plan`` runs them. A folder holds one card: each code scored into it keeps its
row, and a run with other settings than its card's is refused.

Its modules, by job: ``settings`` (the schema, resolved and cut to the source), ``parts`` (the
parts and the plan), ``plan`` (``prepare``: every part's settings, checked), ``run``
(``run_plan``, ``run_scorecard``, the manifest), ``columns`` (a code's row from its parts' rows),
``figure`` (the capacity curves), ``page`` (the card) and ``code_cost`` (the scorecard's own
experiment, not one of the paper's).
"""
