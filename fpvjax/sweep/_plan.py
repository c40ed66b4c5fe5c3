"""What a sweep runs: the swept names, their values, and the members of the batch.

A sweep sets named model leaves (the names of :func:`fpvjax.model.model_parameters`,
SI values) and, optionally, fields of the load case, whose loads are then built on
the host per member and stacked into a batched load pytree:

* ``case.seed`` - the random phases of an irregular sea (Monte Carlo over seeds),
* ``case.wave_height`` [m] and ``case.wave_period`` [s].

``mode="grid"`` runs every combination (the first name varies slowest, as
``numpy.meshgrid(..., indexing="ij")``); ``mode="zip"`` runs the i-th value of every
name together (all lists the same length).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

#: Fields of a :class:`~fpvjax.cases.LoadCase` a sweep may vary, with their SI units.
CASE_FIELDS = {"case.seed": "-", "case.wave_height": "m", "case.wave_period": "s"}
MODES = ("grid", "zip")


@dataclass(frozen=True)
class SweepPlan:
    """The members of a sweep.

    Attributes:
        names: swept names, in the order given.
        values: name -> 1-D array of that name's values (the coordinates).
        mode: ``grid`` or ``zip``.
        table: (n_members, n_names) value of every name for every member, flat order.
        units: name -> SI unit.
    """

    names: tuple[str, ...]
    values: dict
    mode: str
    table: np.ndarray
    units: dict

    @property
    def n_members(self) -> int:
        return int(self.table.shape[0])

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the result arrays before the per-member axes: one axis per name (grid) or ``(n,)`` (zip)."""
        return tuple(len(self.values[n]) for n in self.names) if self.mode == "grid" else (self.n_members,)

    @property
    def dims(self) -> tuple[str, ...]:
        return self.names if self.mode == "grid" else ("run",)

    @property
    def model_names(self) -> tuple[str, ...]:
        """Swept model leaves (set inside JAX)."""
        return tuple(n for n in self.names if n not in CASE_FIELDS)

    @property
    def case_names(self) -> tuple[str, ...]:
        """Swept load-case fields (loads built on the host)."""
        return tuple(n for n in self.names if n in CASE_FIELDS)

    def model_table(self) -> np.ndarray:
        """(n_members, n_model_names) float64 values of the model leaves."""
        idx = [self.names.index(n) for n in self.model_names]
        return np.ascontiguousarray(self.table[:, idx], dtype=float)

    def member_case(self, case, i: int):
        """The load case of member ``i`` (the base case with the swept fields replaced)."""
        if case is None or not self.case_names:
            return case
        changes = {}
        for n in self.case_names:
            v = float(self.table[i, self.names.index(n)])
            field = n.split(".", 1)[1]
            changes[field] = int(round(v)) if field == "seed" else v
        return dataclasses.replace(case, **changes)

    def member_values(self, i: int) -> dict:
        """{name: value} of member ``i`` (seeds as int)."""
        out = {}
        for j, n in enumerate(self.names):
            v = float(self.table[i, j])
            out[n] = int(round(v)) if n == "case.seed" else v
        return out


def make_plan(values: dict, *, mode: str = "grid", parameters: dict | None = None, case=None) -> SweepPlan:
    """Check the swept names and values and lay out the members.

    Args:
        values: {name: sequence of SI values}; names from ``fpvjax params`` or :data:`CASE_FIELDS`.
        mode: ``grid`` (every combination) or ``zip`` (element-wise).
        parameters: the model's parameter table (:func:`fpvjax.model.model_parameters`), for checking names.
        case: the load case (needed for ``case.*`` names).
    Raises:
        ValueError: unknown names, empty or non-finite values, mismatched zip lengths,
            non-positive values of a positive parameter, case fields without a wave case.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}.")
    if not isinstance(values, dict) or not values:
        raise ValueError("values must be a non-empty dict {name: [values]}. Suggested solution: "
                         "sweep(case, {'ropes.diagonal.stiffness': [65.0, 130.0]}).")
    parameters = parameters or {}
    names, cols, units = [], {}, {}
    for name, vals in values.items():
        if name in CASE_FIELDS:
            if case is None or not case.is_wave:
                raise ValueError(f"{name!r} needs a wave load case. Suggested solution: pass case='WIRR1' (or another wave case).")
            if name == "case.seed" and case.kind != "irregular":
                raise ValueError("case.seed only changes an irregular sea. Suggested solution: sweep an irregular case (WIRR1-WIRR3).")
            units[name] = CASE_FIELDS[name]
            positive = name != "case.seed"
        elif name in parameters:
            units[name] = parameters[name].unit
            positive = parameters[name].positive
        else:
            close = [n for n in parameters if n.split(".")[0] == str(name).split(".")[0]][:6]
            raise ValueError(f"unknown parameter {name!r}. Suggested solution: run `fpvjax params` for the list"
                             + (f"; similar names: {', '.join(close)}" if close else "")
                             + f"; case fields: {', '.join(CASE_FIELDS)}.")
        arr = np.atleast_1d(np.asarray(vals, dtype=float))
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"{name}: give a non-empty 1-D list of values, got shape {arr.shape}.")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: every value must be finite, got {arr.tolist()}.")
        if positive and np.any(arr <= 0):
            raise ValueError(f"{name} must be > 0 [{units[name]}], got {arr.tolist()}.")
        if name == "case.seed" and np.any((arr != np.round(arr)) | (arr < 0)):
            raise ValueError(f"case.seed values must be whole numbers >= 0, got {arr.tolist()}.")
        names.append(name)
        cols[name] = arr
    if mode == "zip":
        lengths = {n: cols[n].size for n in names}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"mode='zip' needs equally long value lists, got lengths {lengths}. "
                             "Suggested solution: give every name the same number of values, or use mode='grid'.")
        table = np.stack([cols[n] for n in names], axis=1)
    else:
        grids = np.meshgrid(*[cols[n] for n in names], indexing="ij")
        table = np.stack([g.reshape(-1) for g in grids], axis=1)
    return SweepPlan(names=tuple(names), values=cols, mode=mode, table=table, units=units)
