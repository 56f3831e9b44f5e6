site_name: quadplan
site_description: Quadrotor planning (OMPL), minimum-snap trajectories (cvxpy + Clarabel) and flight simulation in 3-D box worlds
docs_dir: docs
site_dir: out/site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo

hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

exclude_docs: |
  hooks.py

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Guide:
      - Settings and scenario files: settings.md
      - File formats and maps: formats.md
      - The collision model and the free space: collision.md
      - Planning: planning.md
      - Trajectories: trajectories.md
      - Flight: flight.md
      - Benchmarks and sweeps: benchmarks.md
      - Extending: extending.md
  - Reference:
      - Settings reference: reference/settings.md
      - Command-line reference: reference/cli.md
  - Design and notes:
      - Design: design.md
      - Peers: notes/peers.md
      - Measurements: notes/measurements.md
      - References: references.md
  - API:
      - quadplan: api/quadplan.md
      - quadplan.world: api/world.md
      - quadplan.planning: api/planning.md
      - quadplan.trajectory: api/trajectory.md
      - quadplan.flight: api/flight.md
      - quadplan.bench: api/bench.md
      - quadplan.viz: api/viz.md
      - quadplan.cli: api/cli.md
