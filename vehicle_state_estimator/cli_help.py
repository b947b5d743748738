"""One look for every command's ``--help``: defaults shown, plain text, dotted names explained.

``parser()`` builds an ``argparse.ArgumentParser`` whose formatter appends each
option's default (``ArgumentDefaultsHelpFormatter``) and keeps the description's line
breaks; ``plain()`` removes reStructuredText markup (````x````) from docstrings that
are reused as descriptions.
"""

from __future__ import annotations

import argparse
import re
import textwrap

SET_HELP = (
    "override one parameter, NAME=VALUE with VALUE in YAML syntax; NAME is the full "
    "dotted parameter name as in the YAML nesting (vehicle.mass=1200, ukf.alpha=0.01, "
    "topics.imu=/sensors/imu); an unknown NAME is refused with the closest names; "
    "repeatable; applied after --params"
)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults appended to every option's help; description and epilog kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        help_text = action.help or ""
        default = action.default
        # flags (no argument: a store_false's default True reads as "on by default"),
        # repeatable options and options without a default say nothing more.
        silent = action.nargs == 0 or default is None or default is argparse.SUPPRESS
        if silent or default == [] or "%(default)" in help_text or "(default" in help_text:
            return help_text
        return f"{help_text} (default: %(default)s)"


def plain(text: str, width: int = 88) -> str:
    """``text`` without reStructuredText markup (````x```` -> x, ``::``), re-wrapped.

    Paragraphs are filled to ``width``; an indented paragraph (examples) is kept as it is.
    """
    text = re.sub(r"``([^`]*)``", r"\1", textwrap.dedent(text)).replace("::\n", ":\n")
    paragraphs = []
    for paragraph in text.strip("\n").split("\n\n"):
        if any(line.startswith(" ") for line in paragraph.splitlines()):
            paragraphs.append(paragraph.rstrip())
        else:
            paragraphs.append(textwrap.fill(" ".join(paragraph.split()), width))
    return "\n\n".join(paragraphs)


def parser(prog: str, doc: str, epilog: str | None = None) -> argparse.ArgumentParser:
    """An ArgumentParser for ``prog`` described by ``doc`` (a module docstring, made plain)."""
    return argparse.ArgumentParser(
        prog=prog,
        description=plain(doc),
        epilog=plain(epilog) if epilog else None,
        formatter_class=HelpFormatter,
    )
