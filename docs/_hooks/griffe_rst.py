"""Griffe extension: the few reStructuredText roles the docstrings use, rewritten for markdown.

The docstrings are Google style with Sphinx roles inside (``:math:`...```, ``:func:`...```,
``.. math::`` blocks). mkdocstrings renders markdown, so this rewrites them when griffe
loads each object, without touching the sources:

- ``:math:`x```  ->  ``\\(x\\)`` and a ``.. math::`` block  ->  ``\\[ ... \\]`` (rendered by
  ``pymdownx.arithmatex`` and MathJax);
- ``:func:`a.b```, ``:class:``, ``:meth:``, ``:attr:``, ``:mod:``, ``:data:``, ``:exc:``
  ->  inline code (``~a.b`` shows the last name only, as in Sphinx).
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:func|class|meth|attr|mod|data|exc|obj):`~?([^`]+)`")
MATH = re.compile(r":math:`([^`]+)`")
BLOCK = re.compile(r"^(?P<indent>[ \t]*)\.\. math::(?P<first>.*)\n(?P<body>(?:(?P=indent)[ \t]+.*\n|[ \t]*\n)*)", re.MULTILINE)


def _role(match: re.Match) -> str:
    target = match.group(1)
    shown = target.rsplit(".", 1)[-1] if match.group(0).split("`", 1)[1].startswith("~") else target
    return f"`{shown}`"


def _block(match: re.Match) -> str:
    indent = match.group("indent")
    lines = [ln.strip() for ln in (match.group("first") + "\n" + match.group("body")).splitlines() if ln.strip()]
    return f"{indent}\\[\n" + "".join(f"{indent}{ln}\n" for ln in lines) + f"{indent}\\]\n\n"


def rewrite(text: str) -> str:
    """The docstring text with the roles and math blocks in markdown."""
    if not text.endswith("\n"):
        text += "\n"
    text = BLOCK.sub(_block, text)
    text = MATH.sub(lambda m: f"\\({m.group(1)}\\)", text)
    return ROLE.sub(_role, text).rstrip("\n")


class RstRoles(griffe.Extension):
    """Rewrite every loaded object's docstring (see the module docstring)."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rewrite(obj.docstring.value)
