"""Geometry core: one concept a module, pure numpy. Frames and units: ``arti3d.conventions``."""

from arti3d.geometry.axis2d import (
    axis_line_in_image,
    decode_axis_official,
    encode_axis,
    encode_translation_axis,
    translation_direction_px,
)
from arti3d.geometry.axis3d import Axis3D, lift_axis_to_plane, lift_translation_to_plane
from arti3d.geometry.boxes import box_area, box_center, box_iou, mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import Rle, mask_iou, mask_to_polygons, mask_to_rle, polygon_to_mask, rle_to_mask
from arti3d.geometry.motion import (
    rotate_points,
    rotation_4x4,
    rotation_matrices,
    rotation_rt,
    translate_points,
    translation_4x4,
)
from arti3d.geometry.plane import Plane, lift_mask_to_plane, lift_pixels_to_plane, plane_offset_from_depth

__all__ = [
    "Axis3D",
    "Camera",
    "Plane",
    "Rle",
    "axis_line_in_image",
    "box_area",
    "box_center",
    "box_iou",
    "decode_axis_official",
    "encode_axis",
    "encode_translation_axis",
    "lift_axis_to_plane",
    "lift_mask_to_plane",
    "lift_pixels_to_plane",
    "lift_translation_to_plane",
    "mask_iou",
    "mask_to_box",
    "mask_to_polygons",
    "mask_to_rle",
    "plane_offset_from_depth",
    "polygon_to_mask",
    "rle_to_mask",
    "rotate_points",
    "rotation_rt",
    "rotation_4x4",
    "rotation_matrices",
    "translate_points",
    "translation_4x4",
    "translation_direction_px",
]


def __getattr__(name: str) -> object:
    from arti3d.geometry import motion

    if name in motion.DEPRECATED_NAMES:  # the old motion names, deprecated (arti3d.geometry.motion warns)
        return getattr(motion, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
