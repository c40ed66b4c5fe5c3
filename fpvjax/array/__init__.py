"""The array as data: definitions, TOML I/O, lattice builder."""

from ._definition import (
    DOF_NAMES as DOF_NAMES,
    ArrayDefinition as ArrayDefinition,
    ArrayDefinitionError as ArrayDefinitionError,
    Environment as Environment,
    Float as Float,
    FloatType as FloatType,
    Hole as Hole,
    MooringLine as MooringLine,
    Rope as Rope,
)
from ._connectors import (
    Fender as Fender,
    Hinge as Hinge,
    Link as Link,
    hinge_line as hinge_line,
    link_point as link_point,
    shared_edge as shared_edge,
)
from ._panels import Panels as Panels
from ._anchors import AnchorLine as AnchorLine
from ._lattice import (
    corner_holes as corner_holes,
    lattice_array as lattice_array,
    reference_float_type as reference_float_type,
)
from ._toml import (
    array_from_dict as array_from_dict,
    array_to_dict as array_to_dict,
    default_array as default_array,
    load_array as load_array,
    save_array as save_array,
)
