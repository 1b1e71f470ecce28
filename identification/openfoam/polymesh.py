"""Mesh files: the points of a patch from an ASCII polyMesh (``constant/polyMesh``, or a moved
mesh's points at a written time)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["read_patch_points"]


def _foam_list_body(text: str) -> str:
    """The text between the outer parentheses of an OpenFOAM list file (after FoamFile)."""
    body = text[text.index("}", text.index("FoamFile")) + 1:]
    return body[body.index("(") + 1: body.rindex(")")]


def read_patch_points(case_dir, patch: str = "aerofoil", time: str | None = None) -> np.ndarray:
    """Coordinates (M x 3, m) of the mesh points on ``patch`` (ASCII polyMesh); ``time`` (a written
    time folder's name): the moving mesh's points at that time (``<time>/polyMesh/points``)."""
    mesh = Path(case_dir) / "constant" / "polyMesh"
    points_file = mesh / "points" if time is None else Path(case_dir) / str(time) / "polyMesh" / "points"
    if not points_file.is_file():
        raise FileNotFoundError(f"{points_file}: no mesh points written there")
    boundary = (mesh / "boundary").read_text()
    match = re.search(rf"\b{re.escape(patch)}\s*\{{[^}}]*?nFaces\s+(\d+);[^}}]*?startFace\s+(\d+);", boundary, re.S)
    if not match:
        raise ValueError(f"{mesh / 'boundary'}: no patch {patch!r}")
    count, start = int(match.group(1)), int(match.group(2))
    points = np.array([[float(v) for v in line.strip("() \t").split()]
                       for line in _foam_list_body(points_file.read_text()).split("\n") if "(" in line])
    faces = re.findall(r"\d+\(([\d ]+)\)", _foam_list_body((mesh / "faces").read_text()))
    ids = sorted({int(v) for face in faces[start:start + count] for v in face.split()})
    return points[ids]
