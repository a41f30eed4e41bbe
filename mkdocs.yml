site_name: simuser
site_description: Evaluate physical interfaces with a simulated, muscle-driven user.
docs_dir: docs
# Under the git-ignored build/; `make docs` builds it with --strict, so a broken link fails the build.
site_dir: build/site
use_directory_urls: false
exclude_docs: |
  hooks.py
# The experiment logs are reached from experiments/index.md, which lists them all.
not_in_nav: |
  /experiments/*.md
hooks:
  - docs/hooks.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: true
nav:
  - Home: index.md
  - User guide:
      - Running the platform: guide/running.md
      - The web UI: guide/web-ui.md
      - The API: guide/api.md
      - Training and evaluation: guide/training.md
  - Devices: devices.md
  - Design studies: studies.md
  - Tasks and shipped users: tasks.md
  - The environment: environment.md
  - The science: science.md
  - Adding a task: adding-a-task.md
  - Benchmark: benchmark.md
  - Development: development.md
  - API reference: reference/api.md
  - Experiments: experiments/index.md
