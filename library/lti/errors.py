"""The one exception of :mod:`freqsep.library.lti`."""

from __future__ import annotations

__all__ = ["LTIError"]


class LTIError(ValueError):
    """A model was built or combined with inconsistent arguments."""
