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
from sphinx.util import logging

# Autodoc documents the installed wmm and controllers (`pip install -e ".[docs]"`).
from wmm._version import __version__

if TYPE_CHECKING:
    from sphinx.application import Sphinx

ROOT = Path(__file__).resolve().parent.parent
logger = logging.getLogger(__name__)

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


# ------------------------------------------------------------------------------ API pages
#: The package each API page documents. A page with a ``<!-- submodules -->`` line gets a
#: section per public submodule of its package, found in the source tree: a module added
#: later appears without editing the page.
API_PAGES = {
    "api/exceptions": "wmm.exceptions",
    "api/registry": "wmm.registry",
    "api/specs": "wmm.specs",
    "api/log": "wmm.log",
    "api/model": "wmm.model",
    "api/dynamics": "wmm.dynamics",
    "api/testing": "wmm.testing",
    "api/tasks": "wmm.tasks",
    "api/trajectories": "wmm.trajectories",
    "api/paper": "wmm.paper",
    "api/control": "wmm.control",
    "api/controllers": "controllers",
    "api/io": "wmm.io",
    "api/sim": "wmm.sim",
    "api/scenarios": "wmm.scenarios",
    "api/studies": "wmm.studies",
    "api/cli": "wmm.cli",
}
#: Submodules in reading order (the others follow in alphabetical order).
API_ORDER = {
    "wmm.model": ["params", "urdf", "build", "drive", "coordinates", "robot", "robots",
                  "limits"],
    "wmm.dynamics": ["state", "terms"],
    "wmm.tasks": ["task", "position", "orientation", "posture", "stack"],
    "wmm.trajectories": ["base", "line", "circle", "figure_eight"],
    "wmm.control": ["controller"],
    "controllers": ["base", "computed_torque", "pd_gravity", "resolved_rate", "integral",
                    "observer", "adaptive", "replay", "margins"],
    "wmm.io": ["record", "result", "storage", "figures", "viewer", "limit_report"],
    "wmm.sim": ["loop", "native", "sensors", "actuators", "disturbances", "mismatch",
                "perturbations", "plants", "plants.base", "plants.model", "plants.mujoco"],
    "wmm.scenarios": ["scenario", "builtin"],
    "wmm.studies": ["spec", "axes", "run", "execute", "engine", "store", "report", "metrics"],
}
#: Modules documented otherwise, or not at all: the lazy namespace (its names are
#: documented where they are defined), ``python -m wmm``, and the click commands (the
#: command reference shows them).
API_EXCLUDED = {"wmm", "wmm.__main__", "wmm.cli.commands"}


def _public_modules() -> list[str]:
    """Every public module of ``wmm`` and ``controllers`` in the source tree."""
    found = []
    for package in ("wmm", "controllers"):
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            if not any(part.startswith("_") for part in parts):
                found.append(".".join(parts))
    return found


def _submodules(package: str) -> list[str]:
    """The public modules below ``package``, in :data:`API_ORDER`, then alphabetically."""
    below = [m for m in _public_modules() if m.startswith(package + ".")
             and m not in API_EXCLUDED]
    order = [f"{package}.{name}" for name in API_ORDER.get(package, [])]
    return [m for m in order if m in below] + sorted(m for m in below if m not in order)


def _api_sections(app: Sphinx, docname: str, source: list[str]) -> None:
    """Fill a page's ``<!-- submodules -->`` line with a section per submodule."""
    package = API_PAGES.get(docname)
    marker = "<!-- submodules -->"
    if package is None or marker not in source[0]:
        return
    sections = [f"## `{module}`\n\n```{{eval-rst}}\n.. automodule:: {module}\n"
                "   :members:\n   :ignore-module-all:\n```\n" for module in _submodules(package)]
    source[0] = source[0].replace(marker, "\n".join(sections))


def _check_api_coverage(app: Sphinx) -> None:
    """Warn (an error with ``-W``) about a public module that no API page documents."""
    packages = set(API_PAGES.values())
    for module in _public_modules():
        if module in API_EXCLUDED:
            continue
        if not any(module == p or module.startswith(p + ".") for p in packages):
            logger.warning("%s is on no API page: add docs/api/<name>.md for it and list it "
                           "in API_PAGES (docs/conf.py) and in docs/api/index.md", module)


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
    app.connect("source-read", _api_sections)
    app.connect("builder-inited", _check_api_coverage)
    return {"parallel_read_safe": True}
