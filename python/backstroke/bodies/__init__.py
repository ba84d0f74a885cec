"""Bodies as the person: meshes, the ANNY parametric model, shipped samples, landmarks,
placement in the demo's world and geometric D435 frames.

Convention: metres, z up, the person facing −y (the back faces +y), as ANNY gives them.

- :mod:`.mesh`: :class:`BodyMesh` (vertices, triangles, smooth vertex normals, exact
  :meth:`~BodyMesh.closest`), transforms;
- :mod:`.smooth`: :func:`smooth_body`, Loop subdivision to the smooth surface a mesh stands
  for (every loaded body, :data:`SUBDIVISIONS` levels);
- :mod:`.check`: :func:`check_body`, the one-line refusals (millimetres, open back, …);
- :mod:`.load`: :func:`load_body` (FILE, ``sample:NAME``, ``anny:...``), :func:`list_samples`;
- :mod:`.anny`: ANNY bodies (optional extra ``[anny]``), phenotypes and postures;
- :mod:`.landmarks`: the back's midline, the C7 level, :func:`stroke_points`;
- :mod:`.placement`: :func:`place_body` (world pose, camera, stroke pixels);
- :mod:`.render`: :func:`render_depth`, a D435 frame without physics;
- :mod:`.raster`: orthographic height maps of a mesh;
- :mod:`.make_samples`: the script that made the shipped samples.
"""

from __future__ import annotations

from .anny import ADULT_AGE, PHENOTYPE_KEYS, POSTURES, AnnyPhenotype, anny_body
from .check import check_body
from .landmarks import BackLandmarks, StrokeLine, back_landmarks, stroke_points
from .load import list_samples, load_body, parse_anny_spec, sample_index
from .mesh import BodyMesh, ClosestPoints, vertex_normals, yaw_matrix
from .placement import (
    DEFAULT_TARGET_M,
    Placement,
    camera_pose,
    d435_intrinsics,
    place_body,
    project,
)
from .smooth import SUBDIVISIONS, smooth_body

__all__ = [
    "ADULT_AGE",
    "DEFAULT_TARGET_M",
    "PHENOTYPE_KEYS",
    "POSTURES",
    "SUBDIVISIONS",
    "AnnyPhenotype",
    "BackLandmarks",
    "BodyMesh",
    "ClosestPoints",
    "Placement",
    "StrokeLine",
    "anny_body",
    "back_landmarks",
    "camera_pose",
    "check_body",
    "d435_intrinsics",
    "list_samples",
    "load_body",
    "parse_anny_spec",
    "place_body",
    "project",
    "sample_index",
    "smooth_body",
    "stroke_points",
    "vertex_normals",
    "yaw_matrix",
]
