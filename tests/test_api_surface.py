"""The public API is exactly what is listed here (kornia's test_api_surface)."""

from __future__ import annotations

import arti3d

EXPECTED = {"Arti3dError", "Articulation", "Camera", "Detector", "FrameDetection", "RunConfig", "Track", "VideoResult",
            "__version__", "analyze"}


def test_public_api() -> None:
    assert set(arti3d.__all__) == EXPECTED
    for name in arti3d.__all__:
        assert hasattr(arti3d, name)


def test_dir_lists_the_public_api_only() -> None:
    assert dir(arti3d) == sorted(EXPECTED)


def test_python_names_follow_result_json() -> None:
    # every key of a record's JSON is an attribute of the Python record (type, mask_rle, angle_deg,
    # displacement_m...): what a user reads in result.json, they can write in Python
    from tests.export.scenes import door_scene, drawer_scene

    for scene in (door_scene(), drawer_scene()):
        r = scene.result
        for record in (r.detections[1][0], r.tracks[0], r.articulations[0], r.video):
            assert [k for k in record.to_dict() if not hasattr(record, k)] == [], type(record).__name__
        art = r.articulations[0]
        d = art.to_dict()
        assert art.type == art.kind == d["type"] and art.confidence == d["confidence"]
        assert (list(art.angle_deg or []), list(art.displacement_m or [])) == (d["angle_deg"] or [],
                                                                                d["displacement_m"] or [])
        det = r.detections[1][0]
        assert det.type == det.to_dict()["type"] and det.mask_rle == det.mask
        assert r.tracks[0].type == r.tracks[0].to_dict()["type"]
