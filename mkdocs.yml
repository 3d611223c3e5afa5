# The documentation site: `pip install -e ".[docs]" && mkdocs build --strict` (CI builds it the same way).
# Pages in docs/; the API reference is rendered from the numpydoc docstrings (mkdocstrings); the notebooks
# and NOTES.md stay where they are and docs/hooks.py adds them to the site at build time.
site_name: robust_hsv
site_description: Robust-control design workbench for a flexible air-breathing hypersonic vehicle
docs_dir: docs
strict: true
use_directory_urls: false   # a built site opens from its folder, without a web server

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

extra_css:
  - stylesheets/extra.css

exclude_docs: |   # the build's own code, not pages
  hooks.py
  griffe_roles.py
  __pycache__/

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocs-jupyter:
      execute: false          # the test suite executes every notebook; the site shows them as committed
      include: ["*.ipynb"]
      cache: false            # no cache folder in the working tree
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true
            show_if_no_docstring: false
            extensions:
              - docs/griffe_roles.py

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - How a design is judged: judging.md
  - Synthesis methods:
      - Spec files and methods: synthesis/index.md
      - LQR: synthesis/lqr.md
      - H-infinity output feedback: synthesis/hinf.md
      - H-infinity state feedback: synthesis/hinf_state.md
      - LMI multi-model: synthesis/lmi.md
      - Fixed-structure tuning: synthesis/tuned.md
      - Observer-based (LQG): synthesis/lqg.md
  - Robustness analysis: robustness.md
  - Reproducing the benchmarks: benchmarks.md
  - Notebooks:
      - Plant family: notebooks/01_plant_family.ipynb
      - LQR: notebooks/02_lqr.ipynb
      - H-infinity: notebooks/03_hinf.ipynb
      - LMI: notebooks/04_lmi.ipynb
      - Comparison: notebooks/05_compare.ipynb
      - Turbulence: notebooks/06_turbulence.ipynb
      - Sensor tuning: notebooks/07_sensor_tuning.ipynb
      - Robust tuning: notebooks/08_robust_tuning.ipynb
  - API reference:
      - Base modules: api/base.md
      - Model: api/model.md
      - Uncertainty: api/uncertainty.md
      - Analysis: api/analysis.md
      - Requirements: api/requirements.md
      - Synthesis: api/synthesis.md
      - Validation: api/validation.md
      - Reporting: api/reporting.md
  - Lab notes:
      - About the lab notes: history.md
      - NOTES.md: NOTES.md
