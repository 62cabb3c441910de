site_name: natural-control
site_description: Optimal control with natural images, the tracking benchmark of Loxley's paper
strict: true
exclude_docs: |
  hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - User guide:
      - The task: guide/task.md
      - Codes and extraction: guide/codes.md
      - Experiments: guide/experiments.md
      - Scoring a code: guide/scorecard.md
      - Claims and the report: guide/claims.md
      - Adding an experiment: guide/adding-an-experiment.md
      - The rooms of the package: guide/architecture.md
      - Gymnasium: guide/gymnasium.md
  - Running at paper scale and on a cluster: paper-scale.md
  - Results: results.md
  - Results at paper scale: results-paper.md
  - Benchmarks: benchmarks.md
  - Reference:
      - Command line: reference/cli.md
      - Settings of every experiment: reference/settings.md
      - Python API: reference/api.md
      - Bad inputs: bad-inputs.md
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
