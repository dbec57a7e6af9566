"""Acclaim skeleton files (ASF), as used by the CMU motion capture database."""

from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.errors import DataError, FormatError
from core.io._text import one_line, parse_floats, read_lines, short_list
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


def _axis_rotations(values: npt.NDArray[np.float64], order: str,
                    degrees: bool) -> npt.NDArray[np.float64]:
    """(K, 3, 3) rest axes from (K, 3) angles about X, Y, Z, all in one extrinsic ``order``."""
    # ASF axis orders are extrinsic: "XYZ" rotates about X first (R = Rz Ry Rx).
    angles = values[:, ["XYZ".index(a) for a in order.upper()]]  # (K, 3) in rotation order
    ret: npt.NDArray[np.float64] = Rotation.from_euler(order.lower(), angles,
                                                       degrees=degrees).as_matrix()
    return ret


def _axis_rotation(values: list[float], order: str, degrees: bool) -> npt.NDArray[np.float64]:
    ret: npt.NDArray[np.float64] = _axis_rotations(np.asarray([values], dtype=float), order,
                                                   degrees)[0]
    return ret


def _is_axis_order(order: str) -> bool:
    return sorted(order) == ["X", "Y", "Z"]


_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")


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
    bones: dict[str, dict[str, Any]] = {}
    bone: dict[str, Any] | None = None
    hierarchy: list[tuple[int, list[str]]] = []

    def numbers(tokens: list[str], lineno: int, what: str, n: int, *,
                exact: bool = False) -> list[float]:
        # n numbers after the keyword (anything after them ignored unless ``exact``): a
        # keyword with fewer is a FormatError, not an IndexError some lines on.
        got = parse_floats(tokens[1:] if exact else tokens[1:n + 1], path, lineno, what,
                           finite=True)
        if len(got) != n:
            raise FormatError(f"{what} needs {n} number{'s' * (n > 1)}, found {len(got)}",
                              path=path, line=lineno)
        return got

    def word(tokens: list[str], lineno: int, what: str) -> str:
        if len(tokens) < 2:
            raise FormatError(f"{what} needs a value after {tokens[0]!r}", path=path,
                              line=lineno)
        return tokens[1]

    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith(":"):
            head, *rest = line.split()
            section = head[1:].lower()
            continue
        tokens = line.split()
        key = tokens[0].lower()
        if section == "units":
            if key == "length":
                length_unit = numbers(tokens, lineno, "units length", 1)[0]
                if length_unit <= 0:
                    raise FormatError("units length must be positive", path=path, line=lineno)
            elif key == "angle":
                degrees = word(tokens, lineno, "units angle").lower().startswith("deg")
        elif section == "root":
            if key == "order":
                root_order = [t.lower() for t in tokens[1:]]
                if len(root_order) != len(set(root_order)) or \
                        any(t not in _DOFS for t in root_order):
                    raise FormatError(f"root order must list TX TY TZ RX RY RZ, found "
                                      f"{' '.join(tokens[1:])!r}", path=path, line=lineno)
            elif key == "axis":
                root_axis = word(tokens, lineno, "root axis").upper()
                if not _is_axis_order(root_axis):
                    raise FormatError(f"root axis must be an order of X, Y and Z such as XYZ, "
                                      f"found {tokens[1]!r}", path=path, line=lineno)
            elif key == "position":
                root_position = numbers(tokens, lineno, "root position", 3)
            elif key == "orientation":
                root_orientation = numbers(tokens, lineno, "root orientation", 3)
        elif section == "bonedata":
            if key == "begin":
                bone = {"line": lineno, "dof": (), "axis": ([0.0, 0.0, 0.0], "XYZ")}
            elif key == "end":
                if bone is None:
                    raise FormatError("'end' without 'begin'", path=path, line=lineno)
                for need in ("name", "direction", "length"):
                    if need not in bone:
                        raise FormatError(f"bone has no {need!r}", path=path, line=bone["line"])
                name = bone["name"]
                if name in bones:
                    raise FormatError(f"bone {name!r} is defined twice (first at line "
                                      f"{bones[name]['line']})", path=path, line=bone["line"])
                bones[name] = bone
                bone = None
            elif bone is None:
                raise FormatError(f"expected 'begin' in bonedata, found {tokens[0]!r}",
                                  path=path, line=lineno)
            elif key == "name":
                name = word(tokens, lineno, "a bone's name")
                if name == "root":
                    raise FormatError("a bone cannot be named 'root'; the root is the "
                                      ":root section", path=path, line=lineno)
                bone["name"] = name
            elif key == "direction":
                bone["direction"] = numbers(tokens, lineno, "direction", 3, exact=True)
            elif key == "length":
                bone["length"] = numbers(tokens, lineno, "length", 1)[0]
            elif key == "axis":
                a = parse_floats(tokens[1:4], path, lineno, "axis", finite=True)
                order = tokens[4].upper() if len(tokens) > 4 else "XYZ"
                if len(a) != 3 or not _is_axis_order(order):
                    raise FormatError("axis needs 3 angles and an order such as XYZ",
                                      path=path, line=lineno)
                bone["axis"] = (a, order)
            elif key == "dof":
                dof = tuple(t.lower() for t in tokens[1:])
                bad = [t for t in dof if t not in _DOFS]
                if bad:
                    raise FormatError(f"unknown dof {bad[0]!r}; expected rx ry rz (tx ty tz)",
                                      path=path, line=lineno)
                if len(set(dof)) != len(dof):
                    raise FormatError(f"repeated dof in {' '.join(tokens[1:])!r}", path=path,
                                      line=lineno)
                bone["dof"] = dof
            # Anything else (id, limits and their continuation lines, bodymass...) is
            # advisory here; the humanoid has its own limits.
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            hierarchy.append((lineno, tokens))

    if not bones:
        raise FormatError("no bones found; expected a :bonedata section", path=path)
    metres = INCH / length_unit
    if not math.isfinite(metres):
        raise FormatError(f"units length {length_unit} is too small to convert to metres",
                          path=path)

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
        raise FormatError(f"bones missing from :hierarchy: {short_list(orphans)}", path=path)

    # Order joints parents first (breadth first, each parent's children in the file's bone
    # order); each bone's children are listed once so that this is linear in the bones.
    kids_of: dict[str, list[str]] = {}
    for b in bones:
        kids_of.setdefault(parent_of[b], []).append(b)
    names = ["root"]
    queue = deque(["root"])
    while queue:
        for kid in kids_of.get(queue.popleft(), ()):
            names.append(kid)
            queue.append(kid)
    if len(names) != len(bones) + 1:  # a cycle (a b / b a) hangs bones off nothing
        lost = [b for b in bones if b not in set(names)]
        raise FormatError(f"bones not connected to root in :hierarchy (a cycle?): "
                          f"{short_list(lost)}", path=path)
    index = {n: i for i, n in enumerate(names)}
    ends = [f"{n}_end" for n in names[1:] if n not in kids_of]
    clash = [e for e in ends if e in bones]
    if clash:
        raise FormatError(f"bone {clash[0]!r} has the name of the end site p2v gives the leaf "
                          f"bone {clash[0][:-4]!r}; rename it", path=path)

    vectors: dict[str, npt.NDArray[np.float64]] = {}

    def bone_vector(b: str) -> npt.NDArray[np.float64]:
        v = vectors.get(b)
        if v is None:
            d = np.asarray(bones[b]["direction"], dtype=float)
            big = np.max(np.abs(d))
            if big > 1e150:  # the squares would overflow: scale first (1e308 0 0 is +x)
                d = d / big
            norm = np.linalg.norm(d)
            d = d / norm if norm > 0 else d
            v = vectors[b] = d * bones[b]["length"] * metres
        return v

    all_names: list[str] = []
    parents: list[int] = []
    offsets: list[npt.NDArray[np.float64]] = []
    channels: list[tuple[str, ...]] = []
    orders: list[str] = []
    dofs: dict[str, tuple[str, ...]] = {"root": tuple(root_order)}
    if np.any(np.asarray(root_orientation) != 0):
        root_axes = _axis_rotation(root_orientation, root_axis, degrees)
    else:
        root_axes = np.eye(3)
    axes = np.empty((len(names) + len(ends), 3, 3))
    axes[0] = root_axes
    # The root's rotations follow its axis order; a root order without some rotation just
    # leaves that axis out.
    root_rot = "".join(a for a in root_axis if f"r{a.lower()}" in root_order)
    by_order: dict[str, list[int]] = {}
    for n in names:
        if n == "root":
            all_names.append("root")
            parents.append(-1)
            offsets.append(np.asarray(root_position, float) * metres)
            channels.append(tuple(root_order))
            orders.append(root_rot.lower())
            continue
        doc = bones[n]
        p = parent_of[n]
        by_order.setdefault(doc["axis"][1], []).append(len(all_names))
        all_names.append(n)
        parents.append(index[p])
        offsets.append(np.zeros(3) if p == "root" else bone_vector(p))
        channels.append(doc["dof"])
        orders.append("".join(d[1] for d in doc["dof"] if d.startswith("r")))
        dofs[n] = doc["dof"]
    # One rotation call per axis order, not per bone: scipy's per-call cost dominates.
    for order, js in by_order.items():
        angles = np.array([bones[all_names[j]]["axis"][0] for j in js], dtype=float)
        axes[js] = _axis_rotations(angles, order, degrees)
    # End sites, appended after all bones (parents first still holds).
    for n, e in zip((n for n in names[1:] if n not in kids_of), ends, strict=True):
        all_names.append(e)
        parents.append(index[n])
        offsets.append(bone_vector(n))
        channels.append(())
        orders.append("")
    axes[len(names):] = np.eye(3)
    off = np.array(offsets)
    if not np.all(np.isfinite(off)):  # finite lengths times a large unit can still overflow
        raise FormatError("bone lengths too large to convert to metres", path=path)
    try:
        sk = Skeleton(tuple(all_names), tuple(parents), off, tuple(channels), tuple(orders),
                      axes)
    except DataError as e:  # the checks above should leave none; if one slips, say the file
        raise FormatError(one_line(e, 500), path=path) from None
    return AsfSkeleton(sk, dofs, metres, degrees, os.fspath(path))
