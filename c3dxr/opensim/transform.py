"""The change from a lab frame to OpenSim's, and of length unit, for the TRC and MOT writers and
readers (surface layer: numpy and c3dxr's errors only).

OpenSim's ground frame is Y-up, with X the direction of progression and Z to the right.  A lab
frame is turned into it by a rotation given by name (:data:`ROTATIONS`) or as a 3 x 3 matrix
``R`` whose rows are OpenSim's axes in lab coordinates: ``v_opensim = R @ v_lab``.  Nothing is
guessed: a writer needs the rotation, and a reader given one applies its inverse (``R.T``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..error import C3DError

#: Named lab -> OpenSim rotations.  "z-up": a Z-up lab walked along +X (Y to the left), as most
#: C3D files are; "z-up-y-forward": a Z-up lab walked along +Y (X to the right); "y-up": a lab
#: that is already Y-up with X forward (no change).
ROTATIONS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "z-up": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
    "z-up-y-forward": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
    "y-up": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
}
#: Length units in metres.
METRES = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
TOLERANCE = 1e-6  # how far from orthonormal a given matrix may be


def rotation_matrix(rotation: str | Any) -> np.ndarray:
    """The lab -> OpenSim rotation as a 3 x 3 float64 matrix.

    Parameters
    ----------
    rotation
        A name of :data:`ROTATIONS` or a 3 x 3 rotation matrix (rows: OpenSim's axes in lab
        coordinates).

    Returns
    -------
    numpy.ndarray
        The matrix ``R`` with ``v_opensim = R @ v_lab``.

    Raises
    ------
    C3DError
        For an unknown name, or a matrix that is not 3 x 3, orthonormal and right-handed.
    """
    if isinstance(rotation, str):
        if rotation not in ROTATIONS:
            raise C3DError(f"unknown rotation {rotation!r}; use one of {', '.join(ROTATIONS)} or a 3 x 3 matrix")
        return np.array(ROTATIONS[rotation], dtype=np.float64)
    matrix = np.asarray(rotation, dtype=np.float64)
    if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise C3DError(f"a rotation matrix must be 3 x 3 and finite, not of shape {matrix.shape}")
    if not np.allclose(matrix @ matrix.T, np.eye(3), atol=TOLERANCE) or np.linalg.det(matrix) < 0:
        raise C3DError("the rotation matrix is not a rotation (orthonormal rows, determinant +1)")
    return matrix


def length_scale(source: str, target: str) -> float:
    """The factor that turns lengths in ``source`` units into ``target`` units.

    Parameters
    ----------
    source, target
        "mm", "cm" or "m".

    Returns
    -------
    float
        For example 0.001 from "mm" to "m".

    Raises
    ------
    C3DError
        When either is not one of mm, cm, m.
    """
    for unit in (source, target):
        if unit not in METRES:
            raise C3DError(f"unknown length unit {unit!r}; use one of {', '.join(METRES)}")
    return METRES[source] / METRES[target]


def lab_to_opensim(vectors: np.ndarray, matrix: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Lab vectors in OpenSim's frame.

    Parameters
    ----------
    vectors
        Any shape ending in 3 (x, y, z); NaN stays NaN.
    matrix
        The lab -> OpenSim rotation of :func:`rotation_matrix`.
    scale
        The unit change (:func:`length_scale`), 1 for forces.

    Returns
    -------
    numpy.ndarray
        ``scale * (matrix @ v)`` for each vector ``v``, float64, of the same shape.
    """
    return scale * (np.asarray(vectors, dtype=np.float64) @ matrix.T)


def opensim_to_lab(vectors: np.ndarray, matrix: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """The inverse rotation of :func:`lab_to_opensim`: ``scale * (matrix.T @ v)`` for each
    vector ``v`` (shape ending in 3), float64."""
    return scale * (np.asarray(vectors, dtype=np.float64) @ matrix)
