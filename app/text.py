"""Text from a file, an upload or a client, made safe to show.

viser renders a Markdown element's content with GitHub-flavoured Markdown **and raw HTML,
unsanitised** (its ``rehypeRawDom``): a scenario's ``description`` that holds
``<iframe srcdoc="<script>...">`` would run script in the app's own origin. So every string that
did not come from this program's source (a scenario's name, description, a ghost's label, a file
name, a message that quotes any of them) goes through :func:`plain` before it is put into
Markdown. Our own Markdown (bold, lists, line breaks) is written around it.
"""

from __future__ import annotations

import re

_PUNCTUATION = frozenset("!\"#$%&'()*+,-./:;<=>?@[\\]^_`{|}~")
"""ASCII punctuation: CommonMark lets a backslash make any of these a literal character
(spec 0.31, section 2.4), so an escaped ``<`` starts no tag, ``&`` no entity, ``[`` no link,
``*`` and ``_`` no emphasis, ``#`` no heading, ``|`` no table cell, ``-`` and ``+`` no list."""

_CONTROL = {c: " " for c in [*range(0x00, 0x09), 0x0B, 0x0C, *range(0x0E, 0x20), 0x7F]}
"""Control characters other than tab and line breaks are shown as a space."""


def plain(text: object) -> str:
    """``text`` as Markdown that shows it literally: no HTML, no link, no emphasis.

    Line breaks are kept (a description may have paragraphs); each line's leading spaces are
    dropped, so no line turns into a code block.
    """
    s = str(text).translate(_CONTROL).replace("\r\n", "\n").replace("\r", "\n")
    escaped = "".join("\\" + c if c in _PUNCTUATION else c for c in s)
    return "\n".join(line.lstrip(" \t") for line in escaped.split("\n"))


def file_stem(name: object, fallback: str = "scenario") -> str:
    """A scenario's name (or any text) as the start of a file name in the working folder:
    letters, digits, ``_``, ``-`` and ``.`` only, runs of anything else as one ``-``, no
    leading dot or dash, at most 80 characters (``x/../../../escaped`` → ``x-..-..-..-escaped``
    is then one name, not a path: it has no separator)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", str(name)).strip("-.")[:80].strip("-.")
    return stem or fallback
