"""The error of an array definition that cannot describe a physical array (one class for every array module)."""


class ArrayDefinitionError(ValueError):
    """An array definition that cannot describe a physical array."""
