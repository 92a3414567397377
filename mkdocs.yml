# The docs site: `mkdocs serve` to read it while writing, `mkdocs build --strict` in CI
# (.ci/run), where a broken link, a stale docstring reference or a docstring that
# griffe cannot parse fails the build.
site_name: hqp
site_description: Prioritised (hierarchical) task control of redundant robots
docs_dir: docs
site_dir: build/site   # build/ is git-ignored
strict: true
exclude_docs: |
  _ext/
validation:
  links:
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            extensions:
              # hqp's Sphinx roles (:class:`...`) and #: attribute comments
              - docs/_ext/sphinx_roles.py:SphinxRoles

nav:
  - Home: index.md
  - Guides:
      - Theory of the backends: theory.md
      - Tasks and control: tasks.md
      - "Stacks: expressions and files": stacks.md
      - Robots: robots.md
      - Torque control: dynamics.md
      - Planning: planning.md
      - "Gallery: the lecture's figures": gallery.md
      - Demo: demo.md
      - Benchmarks: benchmarks.md
      - "Reliability: fuzz, soak, faults, load": reliability.md
  - API reference:
      - hqp (core): api/hqp.md
      - hqp.formulas: api/formulas.md
      - hqp.robots: api/robots.md
      - hqp.tasks: api/tasks.md
      - hqp.control: api/control.md
      - hqp.planning: api/planning.md
      - hqp.stacks: api/stacks.md
      - hqp.scenarios: api/scenarios.md
      - hqp.demos: api/demos.md
