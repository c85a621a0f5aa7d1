"""Fixtures of the language tests (defined in language_doubles.py)."""

from language_doubles import cell, registry, write  # noqa: F401
