"""OpenSim's ExternalLoads file: the XML that applies the columns of a ground reaction force
MOT file (:func:`c3dxr.opensim.to_mot`) to a model's bodies (surface layer: the standard
library's XML writer and :mod:`c3dxr.opensim.sto`; never ``c3dxr._records``).

One ExternalForce per prefix (``r``, ``l``, ``1`` …): its force, point and torque identifiers
are ``P_ground_force_v``, ``P_ground_force_p`` and ``P_ground_torque_``, force and point
expressed in ground, as in OpenSim's gait examples.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

from ..error import C3DError
from .sto import FORCE, GRF_COLUMNS, POINT, TORQUE, open_sto
from .text import write_text

OPENSIM_DOCUMENT_VERSION = "40000"  # the document version of OpenSim 4's files


def to_external_loads(
    path: str | os.PathLike[str],
    grf_file: str | os.PathLike[str],
    *,
    bodies: Mapping[str, str],
    name: str = "externalloads",
    overwrite: bool = False,
) -> None:
    """Write an ExternalLoads XML file applying a ground reaction force MOT file's loads.

    Parameters
    ----------
    path
        The XML file to write.
    grf_file
        The MOT file (as :func:`c3dxr.opensim.to_mot` writes it); the XML names it relative to
        the XML's folder when it can.
    bodies
        Column prefix (without its ``_``) -> the model body the load is applied to, e.g.
        ``{"r": "calcn_r", "l": "calcn_l"}`` or ``{"1": "calcn_r"}``.
    name
        The ExternalLoads object's name.
    overwrite
        Replace an existing file.

    Raises
    ------
    C3DError
        When the MOT file lacks one of the nine columns of a prefix (or ``bodies`` is empty).
    FileExistsError
        When ``path`` exists and ``overwrite`` is false.
    """
    if not bodies:
        raise C3DError("bodies names no prefix: give at least one, such as {'r': 'calcn_r'}")
    table = open_sto(grf_file)
    for prefix in bodies:
        missing = [f"{prefix}_{c}" for c in GRF_COLUMNS if f"{prefix}_{c}" not in table]
        if missing:
            raise C3DError(f"{grf_file}: no column(s) {missing} for the prefix {prefix!r}")
    target, data = Path(path), Path(grf_file)
    try:
        datafile = os.path.relpath(data.resolve(), target.resolve().parent)
    except ValueError:  # another drive (Windows)
        datafile = str(data.resolve())
    document = ET.Element("OpenSimDocument", Version=OPENSIM_DOCUMENT_VERSION)
    loads = ET.SubElement(document, "ExternalLoads", name=name)
    objects = ET.SubElement(loads, "objects")
    for prefix, body in bodies.items():
        force = ET.SubElement(objects, "ExternalForce", name=f"{prefix}_ground_reaction")
        for tag, text in (
            ("applied_to_body", body),
            ("force_expressed_in_body", "ground"),
            ("point_expressed_in_body", "ground"),
            ("force_identifier", f"{prefix}_{FORCE}"),
            ("point_identifier", f"{prefix}_{POINT}"),
            ("torque_identifier", f"{prefix}_{TORQUE}"),
        ):
            ET.SubElement(force, tag).text = text
    ET.SubElement(loads, "groups")
    ET.SubElement(loads, "datafile").text = datafile
    ET.indent(document, space="\t")
    text = ET.tostring(document, encoding="unicode")
    write_text(path, ['<?xml version="1.0" encoding="UTF-8" ?>', text], overwrite=overwrite)
