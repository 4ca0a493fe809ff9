#!/usr/bin/env bash
# Build the documentation site into build/docs/html, warnings as errors.
#
#   pip install -e ".[docs]"       # once: Sphinx, furo, MyST, myst-nb, offline MathJax
#   bash scripts/build_docs.sh     # then open build/docs/html/index.html
#
# Extra arguments go to sphinx-build (e.g. -E to reread every page, -j 2).
set -euo pipefail
cd "$(dirname "$0")/.."
exec python -m sphinx -W --keep-going -b html "$@" docs build/docs/html
