"""What a sensor measures: the kinds of ``[sensor] kind`` (issue 10 contract 2).

Each kind names the keys of ``[sensor]`` that hold its identified
parameters (`fields`, in vector order, with their lengths), the parameter
kind the model files them under and what its residual is. Everything that
differs between kinds is read from here or from the kind's model
(`planecal_core.model.model_class`): consumers do not branch on the kind.

* ``laser``: a 1-D distance sensor, ``origin`` (3, m) and beam angles
  ``phi`` (2, rad) in the flange frame; a row is joints and a distance.
* ``probe``: a ball or point ``tip`` (3, m, flange frame) that touches a
  plate; a row is joints and the plate touched.
"""

from __future__ import annotations

from enum import Enum


class MeasurementKind(Enum):
    """A sensor's kind.

    Attributes
    ----------
    key : str
        The profile's ``[sensor] kind`` (and JSON's).
    fields : tuple of (str, int)
        The ``[sensor]`` keys of the identified sensor parameters and their
        lengths, in the parameter vector's order.
    residual : str
        What a row's error is, for reports.
    reads_distance : bool
        A row holds a reading (``Dm``); else it holds only where it touched.
    """

    LASER = ("laser", (("origin", 3), ("phi", 2)), "distance along the beam, measured minus predicted", True)
    PROBE = ("probe", (("tip", 3),), "signed distance of the tip to its plate", False)

    def __init__(self, key: str, fields: tuple[tuple[str, int], ...], residual: str, reads_distance: bool) -> None:
        self.key = key
        self.fields = fields
        self.residual = residual
        self.reads_distance = reads_distance
        #: Sensor parameters in the vector (an attribute: the model's slices ask for it on every evaluation).
        self.n_sensor = sum(n for _, n in fields)

    @classmethod
    def of_key(cls, key: str) -> MeasurementKind:
        """The kind of a ``[sensor] kind`` value (checked at the boundary)."""
        return {kind.key: kind for kind in cls}[key]


__all__ = ["MeasurementKind"]
