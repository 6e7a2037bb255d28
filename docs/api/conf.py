"""Sphinx configuration of vddo's API reference (the public API, ``import vddo``).

Build (offline; the pages load MathJax from its CDN to render the equations)::

    sphinx-build -W --keep-going -b html docs/api <out>
"""

import re
import sys
from pathlib import Path

from sphinx.util import logging

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # the checkout's vddo, also where it is not installed

import vddo  # noqa: E402

project = "vddo"
author = "vddo contributors"
release = version = vddo.__version__
copyright = "vddo contributors, BSD-3-Clause"

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
napoleon_google_docstring = True
napoleon_numpy_docstring = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}
# the docstrings cite equations by tag (G11, M4): the pages say where they come from
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_theme_options = {"nosidebar": False, "page_width": "1100px"}

_logger = logging.getLogger(__name__)

# inline literals, roles and interpreted text: their text is not parsed as markup
_LITERAL = re.compile(r"(``.+?``|:[\w:]+:`[^`]*`|`[^`]*`_?)")
# a run of * that stands alone (an operator: "+ − * / **"), not the start of *emphasis*
_LONE_STARS = re.compile(r"(?<!\S)\*+(?=[\s,;.:)]|$)")


def _plain_text_math(app, what, name, obj, options, lines):
    """vddo's docstrings write their math as plain text (Unicode, read in the source): ``|x|``
    is an absolute value or a norm, never an RST substitution, and a lone ``*`` or ``**`` an
    operator, never emphasis. Escape both outside literals and literal blocks, so that the
    docstrings stay as they read and the reference renders them as written."""
    block = None  # indentation of the paragraph that opened a literal block (``::``)
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if block is not None:
            if not line.strip() or indent > block:
                continue
            block = None
        parts = _LITERAL.split(line)
        for k in range(0, len(parts), 2):
            text = parts[k].replace("|", r"\|")
            parts[k] = _LONE_STARS.sub(lambda m: m.group(0).replace("*", r"\*"), text)
        lines[i] = "".join(parts)
        if line.rstrip().endswith("::"):
            block = indent


def _every_public_name_documented(app, env):
    """A name of ``vddo.__all__`` without its entry in the reference is a warning (so an
    error under ``-W``): the reference covers the whole public API."""
    documented = set(env.domaindata["py"]["objects"])
    for name in vddo.__all__:
        if f"vddo.{name}" not in documented:
            _logger.warning(f"vddo.{name} is in vddo.__all__ but not in the API reference")


def setup(app):
    app.connect("autodoc-process-docstring", _plain_text_math)
    app.connect("env-check-consistency", _every_public_name_documented)
