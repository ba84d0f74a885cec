"""backstroke.bodies.smooth: every loaded body is the smooth (Loop-refined) surface its mesh
stands for, its facets agree with its vertex normals, and the refinement is deterministic."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from backstroke.bodies import SUBDIVISIONS, BodyMesh, back_landmarks, load_body, smooth_body
from backstroke.bodies.mesh import vertex_normals, yaw_matrix
from backstroke.errors import InputError

SAMPLE = "sample:male_middle_average_seated"


@pytest.fixture(scope="module")
def raw() -> BodyMesh:
    return load_body(SAMPLE, subdivisions=0)


@pytest.fixture(scope="module")
def smooth(raw: BodyMesh) -> BodyMesh:
    return smooth_body(raw, SUBDIVISIONS)


def _facet_vs_vertex_normals_deg(b: BodyMesh) -> np.ndarray:
    """On the back region's facets: the angle between each flat facet's normal and the
    vertex normals interpolated at its centroid (what θ_error takes as the truth)."""
    ids = back_landmarks(b).region_faces()
    n = b.vertex_normals[b.faces[ids]].mean(axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    cos = np.clip(np.sum(n * b.face_normals[ids], axis=1), -1.0, 1.0)
    return np.asarray(np.degrees(np.arccos(cos)))


def test_refined_facets_agree_with_the_vertex_normals(raw: BodyMesh, smooth: BodyMesh) -> None:
    assert SUBDIVISIONS == 2 and smooth.subdivisions == 2 and raw.subdivisions == 0
    assert len(smooth.faces) == 16 * len(raw.faces)
    assert smooth.name == raw.name and smooth.phenotype == raw.phenotype
    assert smooth.is_closed and abs(smooth.volume_m3 / raw.volume_m3 - 1) < 0.03
    before, after = _facet_vs_vertex_normals_deg(raw), _facet_vs_vertex_normals_deg(smooth)
    # raw ~11 mm facets: 3.2° median, 7.4° p95; two Loop levels: 0.50°, 1.4°
    assert np.median(before) > 2.0
    assert np.median(after) < 0.75 and np.percentile(after, 95) < 2.0
    assert np.median(after) < 0.25 * np.median(before)


def test_refinement_is_deterministic_and_is_what_load_body_returns(
    raw: BodyMesh, smooth: BodyMesh
) -> None:
    again = smooth_body(raw, SUBDIVISIONS)
    assert np.array_equal(again.vertices_m, smooth.vertices_m)
    assert np.array_equal(again.faces, smooth.faces)
    assert np.array_equal(again.vertex_normals, smooth.vertex_normals)
    loaded = load_body(SAMPLE)  # the default: checked, then refined
    assert loaded.subdivisions == SUBDIVISIONS
    assert np.array_equal(loaded.vertices_m, smooth.vertices_m)
    assert smooth_body(raw, 0) is raw


def test_a_rigid_move_keeps_the_level_and_rotates_the_normals(smooth: BodyMesh) -> None:
    T = yaw_matrix(0.7)
    T[:3, 3] = (0.3, -0.2, 0.1)
    moved = smooth.transformed(T)
    assert moved.subdivisions == smooth.subdivisions
    # the rotated normals are the ones the moved vertices give (angle-weighted: equivariant)
    fresh = vertex_normals(moved.vertices_m, moved.faces)
    assert np.abs(moved.vertex_normals - fresh).max() < 1e-9


def test_bad_levels_and_unrefinable_meshes_are_refused(raw: BodyMesh) -> None:
    for bad in (-1, 4, 1.5, True):
        with pytest.raises(InputError, match="subdivisions"):
            smooth_body(raw, bad)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="subdivisions must be 0"):
        load_body(SAMPLE, subdivisions=9)
    # an edge shared by three triangles has no Loop refinement
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0]])
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 0]])
    with pytest.raises(InputError, match="cannot be smoothed by Loop subdivision"):
        smooth_body(BodyMesh(v, f, "fan"), 1)


def test_the_command_lines_default_to_the_smooth_body() -> None:
    from backstroke.commands import population
    from backstroke.commands.demo_body import add_body_args

    p = argparse.ArgumentParser()
    add_body_args(p)
    assert p.parse_args([]).body_subdivisions == SUBDIVISIONS
    sub = argparse.ArgumentParser().add_subparsers()
    population.add_parser(sub)
    args = sub.choices["population"].parse_args(["--bodies", "1", "--out", "x"])
    assert args.subdivisions == SUBDIVISIONS


def test_the_command_line_levels_are_the_body_codes() -> None:
    from backstroke.bodies.smooth import MAX_SUBDIVISIONS, SUBDIVISIONS
    from backstroke.commands import _args

    assert (_args.BODY_SUBDIVISIONS, _args.MAX_BODY_SUBDIVISIONS) == (
        SUBDIVISIONS,
        MAX_SUBDIVISIONS,
    )
