"""streamplace: robot semantic place recognition on logged image streams."""

from __future__ import annotations

__version__ = "0.1.0"
