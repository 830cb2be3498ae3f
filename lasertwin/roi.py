"""Compatibility name: the region-of-interest code lives in :mod:`lasertwin.region`."""

from __future__ import annotations

from .region import *  # noqa: F401,F403
from .region import __all__  # noqa: F401
