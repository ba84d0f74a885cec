"""The smooth surface a body mesh stands for: Loop subdivision (:func:`smooth_body`).

A body model's mesh is a coarse net over the smooth skin it stands for (ANNY's: 27,420
triangles, ~8 mm edges; the shipped samples: 16,000 triangles, ~11 mm edges). Its flat facets
depart from the vertex normals interpolated across them — the smooth normal every θ_error,
gap and replanner truth here uses — by 3.5–4.5° at the median point of a back facet and up
to 15–19°. A depth camera sees the facets, the MuJoCo height field is resampled from them,
and a planner fine enough to follow them (the surface planner's 1 cm knots) is then judged
against a normal the geometry does not have.

So every simulated body is refined once, where it is loaded (:func:`backstroke.bodies.load_body`,
``subdivisions=SUBDIVISIONS``): the camera's frames (the geometric renderer and the MuJoCo
scene), the height field and the clearance mesh (:class:`backstroke.sim.mesh_back.MeshBack`)
and the truth normals all come from the same refined mesh. Loop's scheme (each triangle into
four, new vertices ⅜·(edge ends) + ⅛·(opposite corners), old ones moved towards their
neighbours; boundary edges by the curve rule) converges to a C²-smooth surface away from
extraordinary vertices, and each level halves the facets' size and their disagreement with
the interpolated normals (measured on back facets, median / 95th percentile point: ANNY raw
3.5° / 9.6°, one level 1.4° / 3.8°, two 0.62° / 1.7°, three 0.30° / 0.84°; README, "The back
as a surface"). The subdivision is trimesh's (a core dependency), deterministic: the same mesh
gives the same refined mesh bit for bit.
"""

from __future__ import annotations

from ..errors import InputError
from .mesh import BodyMesh

__all__ = ["MAX_SUBDIVISIONS", "SUBDIVISIONS", "check_subdivisions", "smooth_body"]

#: Loop subdivisions of every loaded body (ANNY: 27,420 → 438,720 triangles, ~2 mm edges).
SUBDIVISIONS = 2
#: More would be 16× the default's triangles (7 M for ANNY) for no measurable gain.
MAX_SUBDIVISIONS = 3


def check_subdivisions(levels: object) -> int:
    """``levels`` if it is a whole number in 0…:data:`MAX_SUBDIVISIONS`, else
    :class:`InputError`."""
    if isinstance(levels, bool) or not isinstance(levels, int):
        raise InputError(f"subdivisions must be a whole number, got {levels!r}")
    if not 0 <= levels <= MAX_SUBDIVISIONS:
        raise InputError(f"subdivisions must be 0…{MAX_SUBDIVISIONS}, got {levels}")
    return levels


def smooth_body(body: BodyMesh, levels: int = SUBDIVISIONS) -> BodyMesh:
    """``body`` refined by ``levels`` Loop subdivisions (``body`` itself for 0); the result
    keeps the name and phenotype and counts its :attr:`~BodyMesh.subdivisions`. Raises
    :class:`InputError` for a level outside 0…:data:`MAX_SUBDIVISIONS` or a mesh Loop's scheme
    cannot refine (an edge shared by more than two triangles)."""
    if check_subdivisions(levels) == 0:
        return body
    import trimesh.remesh

    try:
        v, f = trimesh.remesh.subdivide_loop(  # type: ignore[no-untyped-call]
            body.vertices_m, body.faces, iterations=levels
        )
    except (ValueError, IndexError) as e:
        raise InputError(
            f"body {body.name!r} cannot be smoothed by Loop subdivision ({e}); "
            "repair the mesh or load it with 0 subdivisions"
        ) from None
    return BodyMesh(v, f, body.name, body.phenotype, subdivisions=body.subdivisions + levels)
