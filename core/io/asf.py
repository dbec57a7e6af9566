"""Acclaim skeleton files (ASF), as used by the CMU motion capture database."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.errors import FormatError
from core.io._text import parse_floats, read_lines
from core.skeleton import Skeleton

__all__ = ["AsfSkeleton", "read_asf"]

INCH = 0.0254
"""Metres per inch: an ASF length of ``1 / units.length`` is one inch."""


@dataclass(frozen=True, eq=False)
class AsfSkeleton:
    """An ASF file read: the joint tree plus what AMC reading needs."""

    skeleton: Skeleton
    """Joints: ``root``, one per bone at the bone's start, ``<bone>_end`` for leaf bones."""
    dofs: dict[str, tuple[str, ...]]
    """Per bone (and ``root``), the AMC value order, each one of tx ty tz rx ry rz."""
    metres_per_unit: float
    """Scale from the file's length unit to metres."""
    degrees: bool
    """Angles in the file (and its AMC files) are in degrees."""
    path: str


def _axis_rotation(values: list[float], order: str, degrees: bool) -> npt.NDArray[np.float64]:
    # ASF axis orders are extrinsic: "XYZ" rotates about X first (R = Rz Ry Rx).
    by_axis = dict(zip("XYZ", values, strict=True))
    angles = [by_axis[a] for a in order.upper()]
    return Rotation.from_euler(order.lower(), angles, degrees=degrees).as_matrix()


def read_asf(path: str | os.PathLike[str]) -> AsfSkeleton:
    """Read an ASF skeleton; lengths become metres, the ``axis`` and dof order are kept."""
    lines = read_lines(path)
    section = ""
    length_unit = 1.0
    degrees = True
    root_order: list[str] = ["tx", "ty", "tz", "rx", "ry", "rz"]
    root_axis = "XYZ"
    root_position = [0.0, 0.0, 0.0]
    root_orientation = [0.0, 0.0, 0.0]
    bones: dict[str, dict] = {}
    bone: dict | None = None
    hierarchy: list[tuple[int, list[str]]] = []
    in_limits = False

    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith(":"):
            head, *rest = line.split()
            section = head[1:].lower()
            in_limits = False
            continue
        tokens = line.split()
        key = tokens[0].lower()
        if section == "units":
            if key == "length":
                length_unit = parse_floats(tokens[1:2], path, lineno, "units length")[0]
                if length_unit <= 0:
                    raise FormatError("units length must be positive", path=path, line=lineno)
            elif key == "angle":
                degrees = tokens[1].lower().startswith("deg")
        elif section == "root":
            if key == "order":
                root_order = [t.lower() for t in tokens[1:]]
                if sorted(root_order) != sorted(set(root_order)) or \
                        any(t not in ("tx", "ty", "tz", "rx", "ry", "rz") for t in root_order):
                    raise FormatError(f"root order must list TX TY TZ RX RY RZ, found "
                                      f"{' '.join(tokens[1:])!r}", path=path, line=lineno)
            elif key == "axis":
                root_axis = tokens[1].upper()
            elif key == "position":
                root_position = parse_floats(tokens[1:4], path, lineno, "root position")
            elif key == "orientation":
                root_orientation = parse_floats(tokens[1:4], path, lineno, "root orientation")
        elif section == "bonedata":
            if key == "begin":
                bone = {"line": lineno, "dof": (), "axis": ([0.0, 0.0, 0.0], "XYZ")}
                in_limits = False
            elif key == "end":
                if bone is None:
                    raise FormatError("'end' without 'begin'", path=path, line=lineno)
                for need in ("name", "direction", "length"):
                    if need not in bone:
                        raise FormatError(f"bone has no {need!r}", path=path, line=bone["line"])
                bones[bone["name"]] = bone
                bone = None
            elif bone is None:
                raise FormatError(f"expected 'begin' in bonedata, found {tokens[0]!r}",
                                  path=path, line=lineno)
            elif key == "name":
                bone["name"] = tokens[1]
            elif key == "direction":
                d = parse_floats(tokens[1:], path, lineno, "direction")
                if len(d) != 3:
                    raise FormatError(f"direction needs 3 numbers, found {len(d)}",
                                      path=path, line=lineno)
                bone["direction"] = d
            elif key == "length":
                bone["length"] = parse_floats(tokens[1:2], path, lineno, "length")[0]
            elif key == "axis":
                a = parse_floats(tokens[1:4], path, lineno, "axis")
                order = tokens[4].upper() if len(tokens) > 4 else "XYZ"
                if len(a) != 3 or sorted(order) != ["X", "Y", "Z"]:
                    raise FormatError("axis needs 3 angles and an order such as XYZ",
                                      path=path, line=lineno)
                bone["axis"] = (a, order)
            elif key == "dof":
                dof = tuple(t.lower() for t in tokens[1:])
                bad = [t for t in dof if t not in ("rx", "ry", "rz", "tx", "ty", "tz")]
                if bad:
                    raise FormatError(f"unknown dof {bad[0]!r}; expected rx ry rz (tx ty tz)",
                                      path=path, line=lineno)
                bone["dof"] = dof
            elif key == "limits" or in_limits:
                in_limits = True  # limits are advisory here; the humanoid has its own
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            hierarchy.append((lineno, tokens))

    if not bones:
        raise FormatError("no bones found; expected a :bonedata section", path=path)
    metres = INCH / length_unit

    parent_of: dict[str, str] = {}
    for lineno, tokens in hierarchy:
        parent, *kids = tokens
        if parent != "root" and parent not in bones:
            raise FormatError(f"unknown bone {parent!r} in hierarchy", path=path, line=lineno)
        for kid in kids:
            if kid not in bones:
                raise FormatError(f"unknown bone {kid!r} in hierarchy", path=path, line=lineno)
            parent_of[kid] = parent
    orphans = [b for b in bones if b not in parent_of]
    if orphans:
        raise FormatError(f"bones missing from :hierarchy: {orphans}", path=path)

    # Order joints parents first (breadth of the file's own order).
    names = ["root"]
    queue = ["root"]
    while queue:
        p = queue.pop(0)
        for kid in bones:
            if parent_of.get(kid) == p:
                names.append(kid)
                queue.append(kid)
    index = {n: i for i, n in enumerate(names)}

    def bone_vector(b: str) -> npt.NDArray[np.float64]:
        d = np.asarray(bones[b]["direction"], dtype=float)
        norm = np.linalg.norm(d)
        d = d / norm if norm > 0 else d
        return d * bones[b]["length"] * metres

    all_names: list[str] = []
    parents: list[int] = []
    offsets: list[npt.NDArray[np.float64]] = []
    channels: list[tuple[str, ...]] = []
    orders: list[str] = []
    axes: list[npt.NDArray[np.float64]] = []
    dofs: dict[str, tuple[str, ...]] = {"root": tuple(root_order)}
    if np.any(np.asarray(root_orientation) != 0):
        root_axes = _axis_rotation(root_orientation, root_axis, degrees)
    else:
        root_axes = np.eye(3)
    for n in names:
        if n == "root":
            all_names.append("root")
            parents.append(-1)
            offsets.append(np.asarray(root_position, float) * metres)
            channels.append(tuple(root_order))
            orders.append(root_axis.lower())
            axes.append(root_axes)
            continue
        b = bones[n]
        p = parent_of[n]
        all_names.append(n)
        parents.append(index[p])
        offsets.append(np.zeros(3) if p == "root" else bone_vector(p))
        channels.append(b["dof"])
        orders.append("".join(d[1] for d in b["dof"] if d.startswith("r")))
        axes.append(_axis_rotation(b["axis"][0], b["axis"][1], degrees))
        dofs[n] = b["dof"]
    # End sites, appended after all bones (parents first still holds).
    for n in names[1:]:
        if not any(parent_of.get(k) == n for k in bones):
            all_names.append(f"{n}_end")
            parents.append(index[n])
            offsets.append(bone_vector(n))
            channels.append(())
            orders.append("")
            axes.append(np.eye(3))
    sk = Skeleton(tuple(all_names), tuple(parents), np.array(offsets), tuple(channels),
                  tuple(orders), np.array(axes))
    return AsfSkeleton(sk, dofs, metres, degrees, os.fspath(path))
