# The documentation site: mkdocs build --strict -f docs/mkdocs.yml (./scripts/test runs it).
# Pages are under docs/pages/; docs/pages/results/ is written by scripts/docs_results.py
# from the JSON in docs/results/; the API reference is generated from the docstrings.
site_name: uasfault
site_description: >-
  A Gymnasium environment for actuator faults on a 6-DOF Aerosonde UAS, with a UKF-bank
  fault detector, PID, fault-tolerant PID and learned controllers.
docs_dir: pages
site_dir: site
strict: true
use_directory_urls: false

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    scheme: default
    primary: indigo

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    not_found: warn
    omitted_files: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: !relative $config_dir/..
      check_paths: true

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [..]
          options:
            docstring_style: google
            extensions:
              - griffe_rst.py
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true

nav:
  - Home: index.md
  - Tutorials:
      - A first flight with a fault: tutorials/first-flight.md
      - Training a fault-tolerant policy: tutorials/training.md
      - The fault-detection campaign: tutorials/fdi-campaign.md
      - Your own airframe: tutorials/airframe.md
      - Campaigns on Ray: tutorials/ray.md
  - Guide:
      - The environment in full: guide/environment.md
      - Design and modelling choices: guide/design.md
      - Sensor suites and sensor faults: guide/sensors.md
  - Results:
      - results/index.md
      - Controllers: results/controllers.md
      - Fault detection: results/detection.md
      - The PID on a small UAS's sensors: results/sensors.md
      - Speed: results/speed.md
  - History:
      - history/index.md
      - The detector and its campaign: history/detector.md
      - Learned controllers, round by round: history/training.md
      - Speed and compilation: history/speed.md
      - Test-suite timings: history/tests.md
  - API reference:
      - reference/index.md
      - uasfault_env: reference/uasfault_env.md
      - detectors: reference/detectors.md
      - agents: reference/agents.md
  - Changelog: changelog.md
  - Citing and licence: citing.md
