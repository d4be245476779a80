# The documentation site: `mkdocs build --strict` (run by scripts/test.sh) fails on a broken link or a page left out of the nav.
site_name: cocotasks
docs_dir: docs
site_dir: build/site
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - The demo world: demo.md
  - Installing: install.md
  - Annotators: annotators.md
  - Dataset maintainers: maintainers.md
  - File formats: file-formats.md
  - The vote table: votes.md
  - Quality control: quality.md
  - Security and deployment: security.md
  - Serving and upgrading: deployment.md
  - Researchers: researchers.md
  - Reproducing the paper: reproduce.md
  - Predictions and results files: predictions.md
  - Protocols (paper and authors): protocols.md
  - The scene transformer: scene-transformer.md
  - Looking at results: results.md
  - Differences from the paper: differences.md
  - Benchmarks: benchmarks.md
  - Development: development.md
