"""The connector elements (hinges, links, fenders) of an array definition, in one call."""

from __future__ import annotations

from ..array import ArrayDefinition
from ._fender import fenders_from_array
from ._hinge import hinges_from_array
from ._link import links_from_array


def connectors_from_array(array: ArrayDefinition) -> tuple:
    """The ``hinges``, ``links`` and ``fenders`` elements of ``array`` (those it has; empty without connectors)."""
    built = (hinges_from_array(array), links_from_array(array), fenders_from_array(array))
    return tuple(e for e in built if e is not None)
