"""Errors a command reports to its user, in a module of their own: a process can catch one without importing
what raises it (booster.mission's pydantic is a fifth of a second of every process's start)."""

from __future__ import annotations


class MissionError(Exception):
    """A mission file that cannot be flown. `str()` lists every problem, one per line."""
