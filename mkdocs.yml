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
# Pages written beside this one join the nav when they land (a page listed here but missing fails the build):
# votes.md and file-formats.md after maintainers.md, predictions.md and protocols.md after researchers.md,
# deployment.md after security.md.
nav:
  - Home: index.md
  - The demo world: demo.md
  - Installing: install.md
  - Annotators: annotators.md
  - Dataset maintainers: maintainers.md
  - Quality control: quality.md
  - Security and deployment: security.md
  - Researchers: researchers.md
  - Looking at results: results.md
  - Differences from the paper: differences.md
  - Benchmarks: benchmarks.md
  - Development: development.md
