# The documentation site: `mkdocs serve` (live preview), `mkdocs build --strict` (what
# tests/test_docs_site.py runs). The pages are the Markdown files of docs/; the figures and the
# published data (PNG, JSON, CSV) are copied beside them.
site_name: hybridsusp-mj
site_description: MuJoCo simulator of the hybrid suspension quarter-car test rig
repo_name: hybridsusp-mj
docs_dir: docs
strict: true
use_directory_urls: false

exclude_docs: |
  *.py
  __pycache__/

validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: sphinx
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - User guide:
      - Running the rig: running.md
      - Controllers and plug-ins: controllers.md
      - Outputs and the HTML report: outputs.md
      - Interactive viewer: viewer.md
      - Cluster runs: cluster.md
      - Command line: cli.md
      - Python API: python-api.md
      - Calibrating to measurements: identification.md
      - Gymnasium and FMI: gymnasium-fmi.md
  - Physics:
      - Equations and parameters: physics.md
      - The model and its assumptions: model.md
      - Power on one basis: power.md
  - Validation: validation.md
  - The comparison: comparison.md
  - Benchmarks: benchmarks.md
  - Robustness and limitations: limitations.md
  - Input guards: guards.md
  - Reproducing published results: reproducing.md
  - API reference:
      - Simulator: api/simulator.md
      - Scenario: api/scenario.md
      - Rig: api/rig.md
      - Controllers: api/controllers.md
      - Metrics: api/metrics.md
      - Roads: api/roads.md
      - Damper: api/damper.md
      - Hydraulics: api/hydraulics.md
  - Contributing: contributing.md
  - Changelog: changelog.md
