"""The paper's experiments and ours, one module each, ending with its ``EXPERIMENT``
(``natural_control.engine.contract.Experiment``); what several share is in ``shared``.

``MODULES`` registers them with the engine (``natural_control.engine.registry``), which imports
each only when its experiment is first asked for.
"""

MODULES = {  # CLI name -> module of this package, in the order of the paper
    "horizon": "horizon",
    "initial-states": "initial_states",
    "discounted": "discounted",
    "iterations": "iterations",
    "capacity": "capacity",
    "table1-images": "table1_images",
    "tracking-cost": "tracking_cost",
    "all-initial-states": "all_initial_states",
    "partial-training": "partial_training",
    "paper-solver": "paper_solver",
    "mechanism": "mechanism",
    "generalisation": "generalisation",
    "deep-baseline": "deep_baseline",
}
