"""Edits of a scenario as pure functions: a scenario and values in, the edited scenario out,
each value checked by the table of fields (:mod:`app.scenario.fields`), else
:class:`~app.scenario.fields.FieldError` naming the field, the value and what is allowed, and
nothing made. The live state (:class:`app.live.state.AppState`) swaps the result in under its
lock and records the undo; these are tested alone."""

from __future__ import annotations

from dataclasses import replace

from app.scenario.fields import MAX_BOOKMARKS, FieldError, field
from app.scenario.model import Bookmark, Scenario


def bookmark_index(s: Scenario, k) -> int:
    """``k`` if ``s`` has a bookmark ``k``, else FieldError."""
    if not isinstance(k, int) or not 0 <= k < len(s.bookmarks):
        raise FieldError(
            f"bookmark {k!r}: no such bookmark (there are {len(s.bookmarks)})"
            if s.bookmarks
            else "bookmarks: none yet; add one (Guide tab) first"
        )
    return k


def new_bookmark(title, t, camera=()) -> Bookmark:
    """A bookmark of the run's time ``t`` seen from ``camera`` (6 numbers, or none)."""
    title = field("bookmarks", "title").parse(title, "bookmark title")
    t = field("bookmarks", "t").parse(t, "bookmark t")
    camera = field("bookmarks", "camera").parse(list(camera), "bookmark camera")
    try:
        return Bookmark(title=title, t=t, camera=camera)
    except ValueError as exc:
        raise FieldError(f"bookmark {exc}") from None


def add_bookmark(s: Scenario, bookmark: Bookmark, at: int | None = None) -> Scenario:
    """``s`` with ``bookmark`` after step ``at`` (None: the last)."""
    if len(s.bookmarks) >= MAX_BOOKMARKS:
        raise FieldError(f"bookmarks: {MAX_BOOKMARKS} already; at most {MAX_BOOKMARKS}")
    k = len(s.bookmarks) if at is None else bookmark_index(s, at) + 1
    return replace(s, bookmarks=(*s.bookmarks[:k], bookmark, *s.bookmarks[k:]))


def replace_bookmark(s: Scenario, k: int, bookmark: Bookmark) -> Scenario:
    """``s`` with bookmark ``k`` replaced (a new view or time, another title)."""
    k = bookmark_index(s, k)
    return replace(s, bookmarks=(*s.bookmarks[:k], bookmark, *s.bookmarks[k + 1 :]))


def remove_bookmark(s: Scenario, k: int) -> Scenario:
    """``s`` without bookmark ``k``."""
    k = bookmark_index(s, k)
    return replace(s, bookmarks=s.bookmarks[:k] + s.bookmarks[k + 1 :])
