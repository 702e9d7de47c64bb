site_name: aeromanip
site_description: Modelling, control and simulation of aerial manipulators
copyright: Copyright &copy; the aeromanip developers (BSD-3-Clause)
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model and its corrections: model.md
  - Configuration reference: configuration.md
  - Array layouts: layouts.md
  - File formats: file-formats.md
  - Command line: cli.md
  - Python API: api.md
  - Campaigns and clusters: campaigns.md
  - Notebooks: notebooks.md
  - Performance: performance.md

# the hook fills generated sections (CLI help, dataset tables) when the site is built
hooks:
  - docs/hooks/generated.py

exclude_docs: |
  hooks/

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            # the docstrings are prose with RST-style markup, not Google or NumPy sections
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            show_signature_annotations: true
            separate_signature: true

validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn
