site_name: wallslide
site_description: Wall-contact sliding control of a caged quadrotor - model, controllers, estimators, simulations
docs_dir: docs
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Guides:
      - Configuration: configuration.md
      - Controllers and plug-ins: controllers.md
      - Friction laws: friction.md
      - Actuators: actuators.md
      - Sensors: sensors.md
      - Flight, impact and contact: flight.md
      - Tilt guard and smooth joins: tilt-and-joins.md
      - Sampled-data rate: sampling.md
      - The engine: engine.md
      - Comparing runs: compare.md
      - Animation: animate.md
      - 3D viewer: view.md
      - Monte Carlo on a cluster: cluster.md
      - MuJoCo cross-check: crosscheck.md
      - Interoperability: interop.md
      - "Firmware: generated C": firmware.md
      - Where the paper is wrong: paper-errata.md
      - The vehicle in space (3D): spatial.md
      - Sliding control in space: controller-3d.md
      - Flying in space (runs, scenarios, outputs): space.md
      - Architecture: architecture.md
  - API reference: api.md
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
  - toc:
      permalink: true
  - tables
  - fenced_code
