site_name: fpvjax
site_description: Differentiable simulator for moored, soft-connected arrays of floating solar pontoons
repo_name: fpvjax
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

exclude_docs: |
  _hooks/

hooks:
  - docs/_hooks/fpvjax_docs.py

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

# Equations (the docstrings' LaTeX, see docs/_hooks/griffe_rst.py) are typeset by MathJax in the browser.
extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include: ["examples/*.ipynb"]
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            extensions:
              - docs/_hooks/griffe_rst.py:RstRoles
            docstring_style: google
            # The docstrings give shapes and SI units in words and document related
            # arguments together ("q0, v0: ..."), which griffe would otherwise flag.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]

# Entries whose page is not written yet are left out by the hook (docs/_hooks/fpvjax_docs.py),
# so the slots for the feature pages can stay here; "Examples" is filled from notebooks/*.ipynb.
nav:
  - Home: index.md
  - User guide:
      - Command line: cli.md
      - Python API guide: usage.md
      - Calibration: calibration.md
      - Calibration uncertainty: calibration-uncertainty.md
      - Sweeps and sensitivities: sweeps.md
      - Discrepancy workflow: discovery.md
      - Discovery on unseen effects: discovery-honesty.md
      - Larger arrays: large-arrays.md
      - FPV designs, wind and fatigue: fpv-designs.md
      - The reference study: reference-study.md
  - Physics:
      - How the physics is done: physics.md
      - Model assembly: model-assembly.md
      - Implicit integrator: implicit-integrator.md
      - Nonlinear wave loads: nonlinear-waves.md
      - Validation: validation.md
  - Benchmarks: benchmarks.md
  - Known limits: limits.md
  - Examples: []
  - API reference:
      - fpvjax.array: api/array.md
      - fpvjax.hydro: api/hydro.md
      - fpvjax.model: api/model.md
      - fpvjax.waves: api/waves.md
      - fpvjax.sim: api/sim.md
      - fpvjax.cases: api/cases.md
      - fpvjax.analysis: api/analysis.md
      - fpvjax.calibrate: api/calibrate.md
      - fpvjax.sweep: api/sweep.md
      - fpvjax.discover: api/discover.md
      - fpvjax.fit: api/fit.md
      - fpvjax.io: api/io.md
      - fpvjax.plots: api/plots.md
      - fpvjax.study: api/study.md
  - Contributor notes: contributing.md
