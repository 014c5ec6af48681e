site_name: quadavoid
site_description: Thanh, Phi and Hong's geometric collision-avoidance controller on 6-DOF quadcopter dynamics
strict: true
# file:// friendly: the offline plugin makes the built site work without a server or a network
use_directory_urls: false

theme:
  name: material
  font: false          # no web fonts fetched from elsewhere: the site works offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: Light mode}

hooks:
  - docs/hooks.py

# The offline plugin would load its file:// WebWorker shim from a CDN; this copy (MIT, see its
# header) keeps the search working with no network.
extra:
  polyfills:
    - assets/javascripts/iframe-worker-shim.js

exclude_docs: |
  hooks.py

plugins:
  - search
  - offline
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 3
            show_signature_annotations: true
            separate_signature: true
            returns_named_value: false
            returns_multiple_items: false

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

# A page listed here that does not exist is left out of the nav by docs/hooks.py (on_config)
# with a warning, which fails `mkdocs build --strict`.
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The viewer and editor: viewer.md
  - Scenario files: scenarios.md
  - Physical limits: limits.md
  - The server: server.md
  - HTTP API: api.md
  - Batch runs and Dask: batch.md
  - Python API: python.md
  - Recordings (MCAP, Rerun): mcap.md
  - The method: method.md
  - Benchmarks:
      - Safety: safety.md
      - Many vehicles: swarm.md
      - Clutter and the laws: clutter.md
      - Speed: speed.md
      - Robustness: robustness.md
