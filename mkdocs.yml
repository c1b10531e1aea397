site_name: heli3dof
site_description: Simulation and adaptive control of the 3-DOF laboratory helicopter
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - Reproduction findings: findings.md
  - Gymnasium environments: gym.md
  - Tuning gains: tune.md
  - Comparative study: study.md
  - Running on a rig: rig.md
  - Identifying a rig: identify.md
  - Reference:
      - Scenario files: scenario-reference.md
      - Command line: cli.md
      - Python API: api.md
      - Units: units.md
  - Design notes: design.md
hooks:
  - tools/mkdocs_hooks.py
markdown_extensions:
  - admonition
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
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
