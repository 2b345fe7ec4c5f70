site_name: encircle
site_description: >-
  Encirclement-guaranteed cooperative pursuit with robust (tube) MPC, after Wang, Chen, Pan
  and Zhang (IROS 2021)
docs_dir: docs
site_dir: site
strict: true
# the site works offline and from file:// (no CDN: KaTeX and Pygments' CSS are vendored;
# pages are files, quickstart.html, not folders, so links work without a web server)
use_directory_urls: false
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: readthedocs
  navigation_depth: 3
  # the theme would load highlight.js from a CDN: code is highlighted at build time by
  # Pygments instead (pymdownx.highlight, css/pygments.css), so the site works offline
  highlightjs: false
exclude_docs: |
  hooks/
  *.py
hooks:
  - docs/hooks/cli_reference.py
  - docs/hooks/api_pages.py
  - docs/hooks/import_rules.py
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - pymdownx.highlight:
      use_pygments: true
  - pymdownx.superfences
  - attr_list
  - md_in_html
  # $...$ and $$...$$ become <span|div class="arithmatex">; js/math.js typesets them
  - pymdownx.arithmatex:
      generic: true
extra_css:
  - css/katex/katex.min.css
  - css/pygments.css
  - css/extra.css
extra_javascript:
  - js/katex/katex.min.js
  - js/math.js
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              # reST roles, math, tables, literal blocks and #: comments -> Markdown
              - docs/griffe_sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            show_if_no_docstring: false
            separate_signature: true
            show_signature_annotations: false
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Concepts: concepts.md
  - Architecture: architecture.md
  - Extending: extending.md
  - Command line: cli.md
  - Environments: environments.md
  - Episode viewer: viewer.md
  - Reproduction: reproduction.md
  - Experiments: experiments.md
  - Verification: verification.md
  - Capture time: capture.md
  - Double-integrator pursuers: dynamics.md
  - Several evaders: teams.md
  - API reference:
      - Overview: api.md
      - Core (scenario, sets, geometry): api/core.md
      - Errors: api/errors.md
      - Dynamics: api/dynamics.md
      - Partition (EGP): api/partition.md
      - Tube MPC:
          - encircle.tube: api/tube/index.md
          - sets: api/tube/sets.md
          - qp: api/tube/qp.md
          - solvers: api/tube/solvers.md
          - explicit: api/tube/explicit.md
          - controller: api/tube/controller.md
          - batch: api/tube/batch.md
          - double integrator: api/tube/double-integrator.md
      - Game, simulation, episodes, metrics: api/game.md
      - Batched engine: api/batch.md
      - Strategies: api/strategies.md
      - Evaders: api/evaders.md
      - Several evaders:
          - assignment and rules: api/assignment.md
          - encircle.teams: api/teams.md
          - coordinated evaders: api/coordinated.md
          - plots and animations: api/viz-teams.md
      - Conformance checks: api/testing.md
      - Capture-time lower bound: api/capture-bound.md
      - Compiled kernels: api/kernels.md
      - Verification:
          - encircle.verify: api/verify/index.md
          - falsifier: api/verify/falsifier.md
          - bounds: api/verify/bounds.md
          - campaign: api/verify/campaign.md
          - teams: api/verify/teams.md
      - Experiments:
          - encircle.experiments: api/experiments/index.md
          - plan: api/experiments/plan.md
          - families: api/experiments/families.md
          - executors: api/experiments/executors.md
          - store: api/experiments/store.md
          - analysis: api/experiments/analysis.md
          - commands: api/experiments/commands.md
      - Plots, figures, animations, viewer: api/viz.md
      - Export (MCAP, Rerun): api/export.md
      - Environments: api/envs.md
      - Command line and progress: api/cli.md
