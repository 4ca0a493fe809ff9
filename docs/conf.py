"""Sphinx configuration of wmm's documentation (furo, MyST Markdown, autodoc + napoleon).

Build (from the repository root, with ``pip install -e ".[docs]"``)::

    python -m sphinx -W --keep-going -b html docs build/docs/html

Nothing is downloaded at build time or when the pages are read: MathJax is served from the
site itself (``sphinx-mathjax-offline``), and the notebook is rendered from its stored cells
without being executed.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from sphinx.ext.napoleon.docstring import GoogleDocstring

# Autodoc documents the installed wmm and controllers (`pip install -e ".[docs]"`).
from wmm._version import __version__

if TYPE_CHECKING:
    from sphinx.application import Sphinx

ROOT = Path(__file__).resolve().parent.parent

project = "wmm"
author = "the wmm developers"
copyright = "the wmm developers"
version = release = __version__

extensions = [
    "myst_nb",  # Markdown pages (myst-parser) and the notebook
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 copied into _static: no CDN
    "sphinx.ext.viewcode",
    "sphinx_click",
]

source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
root_doc = "index"

# ------------------------------------------------------------------------------ MyST
# $...$ and $$...$$ for math in the pages (the ```{math} directive works too).
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# ------------------------------------------------------------------------------ notebooks
nb_execution_mode = "off"  # rendered as stored: the viewer needs a meshcat server
nb_merge_streams = True

# ------------------------------------------------------------------------------ autodoc
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
autodoc_default_options = {"show-inheritance": True}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# `Attributes:` as fields, not `.. attribute::` entries: an attribute with a `#:` comment is
# then documented once.
napoleon_use_ivar = True
napoleon_use_rtype = False
napoleon_attr_annotations = True

# ------------------------------------------------------------------------------ HTML
html_theme = "furo"
html_title = f"wmm {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_theme_options = {"navigation_with_keys": True}
mathjax3_config = {"tex": {"tags": "ams"}}


def _attribute_docstring_as_text(self: GoogleDocstring) -> tuple[str, list[str]]:
    """Read an attribute's docstring (a ``#:`` comment) as text, never as ``type: text``.

    Napoleon takes what stands before the first colon of an attribute's docstring for its
    type; wmm's comments are sentences (``#: The paper's initial state (section 4): ...``)
    and the types come from the annotations.
    """
    lines = [self._lines.next(), *self._dedent(self._consume_to_end())]
    return "", self.__class__(lines, self._config).lines()


if hasattr(GoogleDocstring, "_consume_inline_attribute"):
    GoogleDocstring._consume_inline_attribute = _attribute_docstring_as_text


def _skip_namedtuple_fields(app: Sphinx, what: str, name: str, obj: Any, skip: bool,
                            options: Any) -> bool | None:
    """Skip the ``Alias for field number N`` properties of NamedTuples (their class says)."""
    doc = getattr(obj, "__doc__", None) or ""
    if doc.startswith("Alias for field number"):
        return True
    return None


def _changelog(app: Sphinx, docname: str, source: list[str]) -> None:
    """Put the repository's CHANGELOG.md into the changelog page, when there is one."""
    if docname != "changelog":
        return
    marker = "<!-- changelog -->"
    if (ROOT / "CHANGELOG.md").is_file():
        text = ("```{include} ../CHANGELOG.md\n:heading-offset: 1\n:relative-docs: docs/\n"
                ":relative-images:\n```\n")
    else:
        text = ("The repository has no `CHANGELOG.md` yet; when it has one, this page "
                "includes it.\n")
    source[0] = source[0].replace(marker, text)


def setup(app: Sphinx) -> dict[str, Any]:
    """Connect the hooks above."""
    app.connect("autodoc-skip-member", _skip_namedtuple_fields)
    app.connect("source-read", _changelog)
    return {"parallel_read_safe": True}
