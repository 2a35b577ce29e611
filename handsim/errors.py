"""Exceptions raised for bad input. The CLI prints them as one line and exits non-zero."""

from __future__ import annotations


class HandsimError(ValueError):
    """Bad input or an unusable asset; the message names the parameter, rule and value."""


class AssetError(HandsimError):
    """A model or data file is missing or malformed."""
