site_name: virtual-surfaces
site_description: Steer nonholonomic vehicles with virtual surfaces, live in the browser.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - search.suggest
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
exclude_docs: |
  *.py
nav:
  - Getting started: index.md
  - Tutorials:
      - tutorials/index.md
      - tutorials/01-the-idea-in-one-picture.md
      - tutorials/02-surfaces-and-the-bowl.md
      - tutorials/03-the-rolling-loop-s-energy-w.md
      - tutorials/04-the-line-pt-1.md
      - tutorials/05-the-sine-pt-2.md
      - tutorials/06-obstacles-too-weak.md
      - tutorials/07-a-trap-a-local-minimum-of-v.md
      - tutorials/08-barriers-that-hold.md
      - tutorials/09-parking-orient-settle.md
      - tutorials/10-parking-that-works.md
      - tutorials/11-following-a-drawn-path.md
      - tutorials/12-the-robot-rank-4-and-its-conserved-quantity.md
      - tutorials/13-several-vehicles.md
  - User guide:
      - The live app: guide/app.md
      - Replay, compare, share: guide/replay.md
      - The command line: guide/commands.md
      - Scenario files: guide/scenario-files.md
      - Basin maps, studies, fleets: guide/experiments.md
      - From Python and on MuJoCo: guide/python.md
  - Reference:
      - Scenario file fields: reference/scenario-files.md
      - Example scenario files: reference/examples.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Theory:
      - The model and the controller: theory/model.md
      - The report re-run, and strategies that work: theory/strategies.md
      - The report's equations: theory/equations.md
      - Errata: theory/errata.md
  - Performance and reliability:
      - Performance: performance.md
      - Security and reliability: reliability.md
      - What is here (the code): architecture.md
  - Changelog: changelog.md
