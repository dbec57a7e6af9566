"""Standard skeletons recognised from joint names, for motions that come without one.

A CSV (or a skeleton-less NPZ) motion is only channels, ``"<joint>.<dof>"``. When its joint
names follow a rig p2v knows, the rig's joint tree with rest offsets of an adult is attached,
so that everything needing joint positions (Kinematic Centroid Segmentation, limb centroids,
BVH export) works as for a file that carries its skeleton.

Rigs (:data:`RIGS`):

* ``cmu``: the CMU motion capture database's ASF bones (``root``, ``lfemur``, ``ltibia``,
  ``lhumerus``, ...), exactly as :func:`core.io.read_asf` builds subject 86's skeleton: names,
  parents, ASF ``axis`` orientations, extrinsic ``xyz`` Euler angles and offsets (a 1.59 m
  tall adult, head end to toes at rest).
* ``cmu_bvh``: the BVH conversion of the CMU database (``Hips``, ``LHipJoint``, ``LeftUpLeg``,
  ``LowerBack``, ``Neck1``, ``LThumb``, ...) on the same bones and offsets.
* ``mixamo``: Adobe Mixamo (``mixamorig:Hips``, ``Spine1``, ``LeftForeArm``, ``LeftToeBase``,
  fingers, eyes), with or without the ``mixamorig:`` prefix.
* ``lafan``: Ubisoft LaFAN1 and similar BVH (``Hips``, ``LeftUpLeg``, ``LeftToe``, ...).
* ``biovision``: classic BVH (``Hips``, ``Chest``, ``LeftCollar``, ``LeftShoulder``,
  ``LeftElbow``, ``LeftWrist``, ``LeftHip``, ``LeftKnee``, ``LeftAnkle``).
* ``blender``: Blender and Rigify-like bones (``hips``, ``spine``, ``chest``, ``upper_arm.L``,
  ``thigh_r``, ``LeftShin``...), which also covers Unity's humanoid names (``LeftUpperLeg``,
  ``LeftLowerArm``...).
* ``smpl``: the 24 SMPL joints (``pelvis``, ``left_hip``, ``spine1``, ``left_collar``...).

The non-CMU rigs share one body: a 1.75 m adult in T-pose (``biovision``: arms hanging, as
classic BVH files rest), y up, facing +z with the performer's left along +x (the CMU and BVH
convention), root at the origin (its ``t*`` channels give its world position).

Names are compared normalised: case-insensitive, a namespace (``mixamorig:``, ``Character1:``)
or a ``mixamorig_``/``DEF-`` prefix dropped, and ``_ . : - space`` ignored, so ``upper_arm.L``,
``upperarm_l``, ``L_UpperArm`` and ``LeftUpperArm`` are one joint. A rig matches when at least
:data:`MIN_SHARE` of the motion's joints are among its joints and each leg and each arm has a
matched joint; of the rigs that match, the one matching most joints wins, then the one whose
own names (not other spellings) they are, then Mixamo for ``mixamorig`` names, then the
earlier in :data:`RIGS`.

Rotation order: a BVH joint's rotation channels are listed in the order they rotate (intrinsic
Euler), and p2v keeps that order when it writes a BVH motion as CSV, so for the BVH-style rigs a
joint's rotation order is the order of its rotation columns in the motion (``Zrotation
Yrotation Xrotation`` in, ``ZYX`` out); the rig's own ZXY is only what :func:`rig_skeleton`
gives. AMC files are different: their dof order is fixed by the ASF (always x, y, z, extrinsic,
about the ASF ``axis``), whatever order a CSV made from one lists its columns in, so the
``cmu`` rig keeps its own order over the dofs present.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.errors import DataError, ParameterError
from core.motion import Motion
from core.skeleton import DOFS, ROTATION_DOFS, TRANSLATION_DOFS, Skeleton

__all__ = ["RIGS", "MIN_SHARE", "standard_skeleton", "with_standard_skeleton", "rig_skeleton"]

MIN_SHARE = 0.6
"""Least share of a motion's joints that must be a rig's joints for the rig to match."""

_LIMBS = ("left_leg", "right_leg", "left_arm", "right_arm")
_SIDES = {"left": {"Side": "Left", "side": "left", "S": "L", "s": "l"},
          "right": {"Side": "Right", "side": "right", "S": "R", "s": "r"}}


@dataclass(frozen=True, eq=False)
class _Rig:
    """A known rig: its full joint tree and the names each joint answers to."""

    name: str
    names: tuple[str, ...]
    """Canonical joint names, parents first."""
    parents: tuple[int, ...]
    offsets: npt.NDArray[np.float64]
    """(J, 3) float64, rest offset in the parent's frame, metres."""
    axes: npt.NDArray[np.float64]
    """(J, 3, 3) float64, rest orientation of each joint's rotation axes (ASF ``axis``)."""
    dofs: tuple[tuple[str, ...], ...]
    """Per joint, the channels of :func:`rig_skeleton`, in the rig's order."""
    limbs: tuple[str, ...]
    """Per joint, the limb it belongs to (one of ``_LIMBS``) or ''."""
    keys: dict[str, int]
    """Normalised name -> joint index."""
    extrinsic: bool
    """True: ASF-style, lower-case rotation orders in the rig's dof order; False: BVH-style,
    upper-case intrinsic orders in the motion's column order."""


# -- names -----------------------------------------------------------------------------------
_SEP = re.compile(r"[\s_.:\-]+")
_PREFIX = re.compile(r"^(?:mixamorig\d*|def)[\s_.\-]+")


def _normalise(name: str) -> str:
    """The comparison key of a joint name: ``mixamorig:LeftUpLeg`` -> ``leftupleg``."""
    low = name.strip().lower()
    bare = _PREFIX.sub("", low.rsplit(":", 1)[-1])
    return _SEP.sub("", bare) or _SEP.sub("", low)


def _side_keys(side: str, bases: Sequence[str]) -> set[str]:
    # Every way a side is spelled around a base name: lthigh, thighl, leftthigh, thighleft.
    s, word = _SIDES[side]["s"], _SIDES[side]["side"]
    out = set()
    for b in bases:
        k = _normalise(b)
        out |= {s + k, k + s, word + k, k + word}
    return out


def _finalise(name: str, names: list[str], parents: list[int], offsets: list[Any],
              axes: list[Any], dofs: list[tuple[str, ...]], limb_roots: dict[int, str],
              keys: list[set[str]], extrinsic: bool) -> _Rig:
    limbs: list[str] = []
    for j, p in enumerate(parents):
        limbs.append(limb_roots.get(j, limbs[p] if p >= 0 else ""))
    table: dict[str, int] = {}
    for j, ks in enumerate(keys):
        for k in ks | {_normalise(names[j])}:
            if table.setdefault(k, j) != j:
                raise DataError(f"rig {name!r}: the name key {k!r} is claimed by joints "
                                f"{names[table[k]]!r} and {names[j]!r}; expected one joint.")
    return _Rig(name, tuple(names), tuple(parents), np.array(offsets, dtype=np.float64),
                np.array(axes, dtype=np.float64), tuple(dofs), tuple(limbs), table, extrinsic)


_BVH_ORDER = "ZXY"
"""Rotation order of every joint of :func:`rig_skeleton` for the BVH-style rigs."""


# -- the CMU rig -----------------------------------------------------------------------------
# Subject 86 of the CMU database (sessions/demo/86.asf) as read by core.io.read_asf: joint,
# parent, offset in the parent's frame [m], AMC dofs, ASF axis [deg, extrinsic XYZ].
_CMU = (
    ("root", "", (0, 0, 0), "tx ty tz rx ry rz", (0, 0, 0)),
    ("lhipjoint", "root", (0, 0, 0), "", (0, 0, 0)),
    ("rhipjoint", "root", (0, 0, 0), "", (0, 0, 0)),
    ("lowerback", "root", (0, 0, 0), "rx ry rz", (0, 0, 0)),
    ("lfemur", "lhipjoint", (0.0780515, -0.1109554, 0.030721), "rx ry rz", (0, 0, 20)),
    ("rfemur", "rhipjoint", (-0.0887441, -0.1109555, 0.030721), "rx ry rz", (0, 0, -20)),
    ("upperback", "lowerback", (0.0003774, 0.1170473, 0.0051385), "rx ry rz", (0, 0, 0)),
    ("ltibia", "lfemur", (0.1535831, -0.4219663, 0), "rx", (0, 0, 20)),
    ("rtibia", "rfemur", (-0.1670389, -0.4589361, 0), "rx", (0, 0, -20)),
    ("thorax", "upperback", (-0.0003748, 0.1163871, -0.0026707), "rx ry rz", (0, 0, 0)),
    ("lfoot", "ltibia", (0.1541167, -0.4234324, 0), "rx rz", (-90, 0, 20)),
    ("rfoot", "rtibia", (-0.1424351, -0.3913358, 0), "rx rz", (-90, 0, -20)),
    ("lowerneck", "thorax", (-0.000628, 0.1167038, -0.0053029), "rx ry rz", (0, 0, 0)),
    ("lclavicle", "thorax", (-0.000628, 0.1167038, -0.0053029), "ry rz", (0, 0, 0)),
    ("rclavicle", "thorax", (-0.000628, 0.1167038, -0.0053029), "ry rz", (0, 0, 0)),
    ("ltoes", "lfoot", (0.0091156, -0.0250449, 0.1230661), "rx", (-90, 0, 20)),
    ("rtoes", "rfoot", (-0.0025261, -0.005741, 0.1053748), "rx", (-90, 0, -20)),
    ("upperneck", "lowerneck", (-0.0000116, 0.0846372, 0.0092259), "rx ry rz", (0, 0, 0)),
    ("lhumerus", "lclavicle", (0.1777963, 0.0468104, -0.012693), "rx ry rz", (180, -30, -90)),
    ("rhumerus", "rclavicle", (-0.1753003, 0.0515218, -0.0188154), "rx ry rz", (180, 30, 90)),
    ("head", "upperneck", (0.0034316, 0.0849866, -0.0150719), "rx ry rz", (0, 0, 0)),
    ("lradius", "lhumerus", (0.3207377, 0, 0), "rx", (180, -30, -90)),
    ("rradius", "rhumerus", (-0.3313966, 0, 0), "rx", (180, 30, 90)),
    ("lwrist", "lradius", (0.1789921, 0, 0), "ry", (0, 90, 90)),
    ("rwrist", "rradius", (-0.1905502, 0, 0), "ry", (0, -90, -90)),
    ("lhand", "lwrist", (0.0894961, 0, 0), "rx rz", (0, 90, 90)),
    ("lthumb", "lwrist", (0.0894961, 0, 0), "rx rz", (-90, 45, 0)),
    ("rhand", "rwrist", (-0.0952748, 0, 0), "rx rz", (0, -90, -90)),
    ("rthumb", "rwrist", (-0.0952748, 0, 0), "rx rz", (-90, -45, 0)),
    ("lfingers", "lhand", (0.0357119, 0, 0), "rx", (0, 90, 90)),
    ("rfingers", "rhand", (-0.0340505, 0, 0), "rx", (0, -90, -90)),
    ("ltoes_end", "ltoes", (0, 0, 0.0632895), "", (0, 0, 0)),
    ("rtoes_end", "rtoes", (0, 0, 0.0537107), "", (0, 0, 0)),
    ("head_end", "head", (0.0009743, 0.0883187, -0.0066909), "", (0, 0, 0)),
    ("lthumb_end", "lthumb", (0.0292314, 0, 0.0292314), "", (0, 0, 0)),
    ("rthumb_end", "rthumb", (-0.0278716, 0, 0.0278716), "", (0, 0, 0)),
    ("lfingers_end", "lfingers", (0.0287918, 0, 0), "", (0, 0, 0)),
    ("rfingers_end", "rfingers", (-0.0274524, 0, 0), "", (0, 0, 0)),
)
_CMU_LIMB_ROOTS = {"hipjoint": "leg", "clavicle": "arm"}

# The CMU database's BVH conversion names for the same bones (ends follow p2v's BVH reader).
_CMU_BVH_NAMES = {
    "root": "Hips", "lhipjoint": "LHipJoint", "lfemur": "LeftUpLeg", "ltibia": "LeftLeg",
    "lfoot": "LeftFoot", "ltoes": "LeftToeBase", "lowerback": "LowerBack",
    "upperback": "Spine", "thorax": "Spine1", "lowerneck": "Neck", "upperneck": "Neck1",
    "head": "Head", "lclavicle": "LeftShoulder", "lhumerus": "LeftArm",
    "lradius": "LeftForeArm", "lwrist": "LeftHand", "lhand": "LeftFingerBase",
    "lfingers": "LeftHandIndex1", "lthumb": "LThumb",
}


def _cmu_side(name: str) -> tuple[str, str]:
    """(side, base) of a CMU bone name: ``lfemur`` -> (``left``, ``femur``); ('', name)."""
    bones = {row[0] for row in _CMU}
    if name[:1] in "lr" and {"l" + name[1:], "r" + name[1:]} <= bones:
        return ("left" if name[0] == "l" else "right"), name[1:]
    return "", name


def _cmu_bvh_name(bone: str) -> str:
    """The CMU BVH conversion's name of an ASF bone: ``rfemur`` -> ``RightUpLeg``."""
    stem = bone.removesuffix("_end")
    side, base = _cmu_side(stem)
    name = _CMU_BVH_NAMES["l" + base if side else stem]
    if side == "right":
        name = name.replace("Left", "Right", 1) if "Left" in name else "R" + name[1:]
    return name + bone[len(stem):]


def _cmu_rig(name: str, bvh_names: bool) -> _Rig:
    bones = [row[0] for row in _CMU]
    names = [_cmu_bvh_name(b) if bvh_names else b for b in bones]
    parents = [bones.index(row[1]) if row[1] else -1 for row in _CMU]
    leaves = {j for j in range(len(bones)) if j not in parents}
    bvh_rot = tuple("r" + a.lower() for a in _BVH_ORDER)
    axes, dofs, keys = [], [], []
    limb_roots: dict[int, str] = {}
    for j, (bone, parent, _, dof, axis) in enumerate(_CMU):
        side, base = _cmu_side(bone)
        if bvh_names:  # BVH: no rest axes, every joint but the end sites turns in 3 dofs
            axes.append(np.eye(3))
            dofs.append(() if j in leaves else (TRANSLATION_DOFS if j == 0 else ()) + bvh_rot)
            keys.append({_normalise(names[j])})
        else:  # as read_asf: Rotation.from_euler("xyz", axis, degrees=True) for axis XYZ
            axes.append(Rotation.from_euler("xyz", axis, degrees=True).as_matrix())
            dofs.append(tuple(dof.split()))
            keys.append(_side_keys(side, [base]) if side else {_normalise(bone)})
        if not parent:
            keys[-1].add("root")
        if side and base in _CMU_LIMB_ROOTS:
            limb_roots[j] = f"{side}_{_CMU_LIMB_ROOTS[base]}"
    return _finalise(name, names, parents, [row[2] for row in _CMU], axes, dofs, limb_roots,
                     keys, extrinsic=not bvh_names)


# -- the shared body of the BVH-style rigs ---------------------------------------------------
# Rest positions [m] of a 1.75 m adult in T-pose: y up, facing +z, the performer's left +x,
# feet on the floor (segment lengths after Drillis & Contini's fractions of height). Left side
# only; the right side mirrors x.
_BODY: dict[str, tuple[float, float, float]] = {
    "root": (0.0, 0.98, 0.0),
    "spine": (0.0, 1.08, -0.01),
    "spine1": (0.0, 1.20, -0.015),
    "spine2": (0.0, 1.32, -0.015),
    "neck": (0.0, 1.50, -0.02),
    "head": (0.0, 1.60, 0.0),
    "head_end": (0.0, 1.75, 0.02),
    "eye": (0.032, 1.67, 0.085),
    "clavicle": (0.04, 1.44, 0.0),
    "shoulder": (0.18, 1.42, -0.02),
    "elbow": (0.46, 1.42, -0.03),
    "wrist": (0.71, 1.42, -0.02),
    "hand": (0.805, 1.42, -0.02),
    # Arms hanging, the rest pose of classic Biovision files.
    "elbow_down": (0.19, 1.13, -0.03),
    "wrist_down": (0.20, 0.88, -0.02),
    "hand_down": (0.205, 0.785, -0.02),
    "hip": (0.09, 0.91, 0.0),
    "knee": (0.09, 0.50, 0.01),
    "ankle": (0.09, 0.08, -0.03),
    "ball": (0.09, 0.02, 0.11),
    "toe_end": (0.09, 0.02, 0.18),
}
# Fingers, palm down: knuckle offset from the wrist, the three phalanx lengths [m] and their
# direction; the thumb points forward and out.
_FINGERS = {"Thumb": ((0.025, -0.01, 0.02), (0.04, 0.032, 0.028), (0.7, -0.2, 0.68)),
            "Index": ((0.09, 0.0, 0.027), (0.04, 0.025, 0.02), (1.0, 0.0, 0.0)),
            "Middle": ((0.095, 0.0, 0.005), (0.045, 0.028, 0.02), (1.0, 0.0, 0.0)),
            "Ring": ((0.088, 0.0, -0.015), (0.042, 0.027, 0.02), (1.0, 0.0, 0.0)),
            "Pinky": ((0.08, 0.0, -0.035), (0.032, 0.02, 0.018), (1.0, 0.0, 0.0))}


def _finger_points() -> dict[str, tuple[float, float, float]]:
    """Body points ``thumb1`` .. ``pinky4`` (knuckle to tip) of the left hand."""
    out = {}
    for finger, (knuckle, lengths, direction) in _FINGERS.items():
        d = np.asarray(direction) / np.linalg.norm(direction)
        p = np.asarray(_BODY["wrist"]) + knuckle
        for k in range(4):
            out[f"{finger.lower()}{k + 1}"] = (float(p[0]), float(p[1]), float(p[2]))
            if k < 3:
                p = p + d * lengths[k]
    return out


_BODY.update(_finger_points())

# A row: joint name (``{Side}``/``{side}``/``{S}``/``{s}`` make a left and a right joint),
# parent, body point, limb it starts ('leg', 'arm' or ''), other names (sided joints: bases
# that take any side spelling; others: whole names).
_Row = tuple[str, str, str, str, tuple[str, ...]]

_MIXAMO: tuple[_Row, ...] = (
    ("Hips", "", "root", "", ("root",)),
    ("Spine", "Hips", "spine", "", ()),
    ("Spine1", "Spine", "spine1", "", ()),
    ("Spine2", "Spine1", "spine2", "", ()),
    ("Neck", "Spine2", "neck", "", ()),
    ("Head", "Neck", "head", "", ()),
    ("HeadTop_End", "Head", "head_end", "", ()),
    ("{Side}Eye", "Head", "eye", "", ()),
    ("{Side}Shoulder", "Spine2", "clavicle", "arm", ()),
    ("{Side}Arm", "{Side}Shoulder", "shoulder", "", ()),
    ("{Side}ForeArm", "{Side}Arm", "elbow", "", ()),
    ("{Side}Hand", "{Side}ForeArm", "wrist", "", ()),
    *((f"{{Side}}Hand{f}{k}", f"{{Side}}Hand{f}{k - 1}" if k > 1 else "{Side}Hand",
       f"{f.lower()}{k}", "", ()) for f in _FINGERS for k in range(1, 5)),
    ("{Side}UpLeg", "Hips", "hip", "leg", ()),
    ("{Side}Leg", "{Side}UpLeg", "knee", "", ()),
    ("{Side}Foot", "{Side}Leg", "ankle", "", ()),
    ("{Side}ToeBase", "{Side}Foot", "ball", "", ()),
    ("{Side}Toe_End", "{Side}ToeBase", "toe_end", "", ()),
)

_LAFAN: tuple[_Row, ...] = (
    ("Hips", "", "root", "", ("root",)),
    ("{Side}UpLeg", "Hips", "hip", "leg", ()),
    ("{Side}Leg", "{Side}UpLeg", "knee", "", ()),
    ("{Side}Foot", "{Side}Leg", "ankle", "", ()),
    ("{Side}Toe", "{Side}Foot", "ball", "", ()),
    ("{Side}Toe_end", "{Side}Toe", "toe_end", "", ()),
    ("Spine", "Hips", "spine", "", ()),
    ("Spine1", "Spine", "spine1", "", ()),
    ("Spine2", "Spine1", "spine2", "", ()),
    ("Neck", "Spine2", "neck", "", ()),
    ("Head", "Neck", "head", "", ()),
    ("Head_end", "Head", "head_end", "", ()),
    ("{Side}Shoulder", "Spine2", "clavicle", "arm", ()),
    ("{Side}Arm", "{Side}Shoulder", "shoulder", "", ()),
    ("{Side}ForeArm", "{Side}Arm", "elbow", "", ()),
    ("{Side}Hand", "{Side}ForeArm", "wrist", "", ()),
    ("{Side}Hand_end", "{Side}Hand", "hand", "", ()),
)

# Classic BVH: LeftShoulder is the shoulder joint (Mixamo's LeftArm), the arms hang at rest.
_BIOVISION: tuple[_Row, ...] = (
    ("Hips", "", "root", "", ("root", "hip", "pelvis")),
    ("{Side}Hip", "Hips", "hip", "leg", ("thigh", "upleg")),
    ("{Side}Knee", "{Side}Hip", "knee", "", ()),
    ("{Side}Ankle", "{Side}Knee", "ankle", "", ("foot",)),
    ("{Side}Toe", "{Side}Ankle", "ball", "", ("toes",)),
    ("{Side}Toe_end", "{Side}Toe", "toe_end", "", ()),
    ("Chest", "Hips", "spine1", "", ("spine", "chest1")),
    ("Chest2", "Chest", "spine2", "", ("spine1", "upperchest")),
    ("Neck", "Chest2", "neck", "", ()),
    ("Head", "Neck", "head", "", ()),
    ("Head_end", "Head", "head_end", "", ()),
    ("{Side}Collar", "Chest2", "clavicle", "arm", ("clavicle",)),
    ("{Side}Shoulder", "{Side}Collar", "shoulder", "", ("upperarm",)),
    ("{Side}Elbow", "{Side}Shoulder", "elbow_down", "", ("forearm",)),
    ("{Side}Wrist", "{Side}Elbow", "wrist_down", "", ("hand",)),
    ("{Side}Wrist_end", "{Side}Wrist", "hand_down", "", ()),
)

_BLENDER: tuple[_Row, ...] = (
    ("hips", "", "root", "", ("root", "pelvis", "hip")),
    ("spine", "hips", "spine", "", ()),
    ("chest", "spine", "spine1", "", ()),
    ("upper_chest", "chest", "spine2", "", ()),
    ("neck", "upper_chest", "neck", "", ()),
    ("head", "neck", "head", "", ()),
    ("head_end", "head", "head_end", "", ()),
    ("shoulder.{S}", "upper_chest", "clavicle", "arm", ("shoulder", "clavicle", "collar")),
    ("upper_arm.{S}", "shoulder.{S}", "shoulder", "", ("upper_arm", "upperarm")),
    ("forearm.{S}", "upper_arm.{S}", "elbow", "", ("forearm", "lowerarm")),
    ("hand.{S}", "forearm.{S}", "wrist", "", ("hand",)),
    ("hand.{S}_end", "hand.{S}", "hand", "", ()),
    ("thigh.{S}", "hips", "hip", "leg", ("thigh", "upperleg")),
    ("shin.{S}", "thigh.{S}", "knee", "", ("shin", "calf", "lowerleg")),
    ("foot.{S}", "shin.{S}", "ankle", "", ("foot",)),
    ("toe.{S}", "foot.{S}", "ball", "", ("toe", "toes")),
    ("toe.{S}_end", "toe.{S}", "toe_end", "", ()),
)

# SMPL's 24 joints in SMPL's own order (the sided rows expand left, right), and a head end.
_SMPL: tuple[_Row, ...] = (
    ("pelvis", "", "root", "", ("root", "hips")),
    ("{side}_hip", "pelvis", "hip", "leg", ()),
    ("spine1", "pelvis", "spine", "", ()),
    ("{side}_knee", "{side}_hip", "knee", "", ()),
    ("spine2", "spine1", "spine1", "", ()),
    ("{side}_ankle", "{side}_knee", "ankle", "", ()),
    ("spine3", "spine2", "spine2", "", ()),
    ("{side}_foot", "{side}_ankle", "ball", "", ()),
    ("neck", "spine3", "neck", "", ()),
    ("{side}_collar", "spine3", "clavicle", "arm", ()),
    ("head", "neck", "head", "", ()),
    ("{side}_shoulder", "{side}_collar", "shoulder", "", ()),
    ("{side}_elbow", "{side}_shoulder", "elbow", "", ()),
    ("{side}_wrist", "{side}_elbow", "wrist", "", ()),
    ("{side}_hand", "{side}_wrist", "hand", "", ()),
    ("head_end", "head", "head_end", "", ()),
)

def _base(template: str) -> str:
    """The side-free part of a sided name: ``{Side}UpLeg`` -> ``UpLeg``."""
    return re.sub(r"\{(?:Side|side|S|s)\}", "", template)


def _body_rig(name: str, rows: Sequence[_Row]) -> _Rig:
    names: list[str] = []
    parents: list[int] = []
    points: list[npt.NDArray[np.float64]] = []
    keys: list[set[str]] = []
    limb_roots: dict[int, str] = {}
    for template, parent, point, limb, others in rows:
        sided = "{" in template
        for side in ("left", "right") if sided else ("",):
            fmt = _SIDES.get(side, {})
            joint = template.format(**fmt)
            names.append(joint)
            parents.append(names.index(parent.format(**fmt)) if parent else -1)
            p = np.array(_BODY[point], dtype=np.float64)
            if side == "right":
                p[0] = -p[0]
            points.append(p)
            if sided:
                # The template's own base takes any side spelling too: LeftUpLeg, upleg_l.
                base = _base(template).strip("_.")
                keys.append(_side_keys(side, [base, *others]) | {_normalise(joint)})
            else:
                keys.append({_normalise(joint), *(_normalise(o) for o in others)})
            if limb:
                limb_roots[len(names) - 1] = f"{side}_{limb}"
    pos = np.array(points)
    # The root stays at the origin: its translation channels carry its world position.
    offsets = [np.zeros(3) if p < 0 else pos[j] - pos[p] for j, p in enumerate(parents)]
    leaves = {j for j in range(len(names)) if j not in parents}
    rot = tuple("r" + a.lower() for a in _BVH_ORDER)
    dofs = [TRANSLATION_DOFS + rot if p < 0 else (() if j in leaves else rot)
            for j, p in enumerate(parents)]
    return _finalise(name, names, parents, offsets, [np.eye(3)] * len(names), dofs, limb_roots,
                     keys, extrinsic=False)


# Ties go to the earlier rig: the common ones first, the CMU BVH conversion (which shares most
# of its names with Mixamo) last.
_RIGS: dict[str, _Rig] = {
    "cmu": _cmu_rig("cmu", bvh_names=False),
    "mixamo": _body_rig("mixamo", _MIXAMO),
    "lafan": _body_rig("lafan", _LAFAN),
    "biovision": _body_rig("biovision", _BIOVISION),
    "blender": _body_rig("blender", _BLENDER),
    "smpl": _body_rig("smpl", _SMPL),
    "cmu_bvh": _cmu_rig("cmu_bvh", bvh_names=True),
}

RIGS: tuple[str, ...] = tuple(_RIGS)
"""Names of the rigs :func:`standard_skeleton` knows, in the order ties are broken."""


# -- matching --------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Match:
    rig: _Rig
    joints: dict[str, list[str]]
    """Motion joint -> its dofs, in the motion's column order."""
    mapped: dict[int, str]
    """Rig joint index -> the motion joint it is."""
    unknown: tuple[str, ...]
    """Motion joints the rig does not have."""
    exact: int
    """How many motion joints have a rig joint's own name (not one of its other spellings)."""
    hinted: bool
    """The names carry the rig's prefix (``mixamorig:``)."""

    @property
    def rank(self) -> tuple[int, int, bool]:
        """Order of preference among matching rigs: most joints, most own names, prefix."""
        return len(self.mapped), self.exact, self.hinted

    @property
    def share(self) -> float:
        return len(self.mapped) / max(len(self.joints), 1)

    @property
    def missing_limbs(self) -> list[str]:
        have = {self.rig.limbs[j] for j in self.mapped}
        return [limb for limb in _LIMBS if limb not in have]

    @property
    def ok(self) -> bool:
        return self.share >= MIN_SHARE and not self.missing_limbs


def _split(channels: Sequence[str]) -> dict[str, list[str]] | None:
    """Motion joint -> dofs in column order, or None when a channel is not ``<joint>.<dof>``."""
    joints: dict[str, list[str]] = {}
    for c in channels:
        joint, _, dof = str(c).rpartition(".")
        if not joint or dof not in DOFS:
            return None
        if dof not in joints.setdefault(joint, []):
            joints[joint].append(dof)
    return joints


def _match(rig: _Rig, joints: dict[str, list[str]]) -> _Match:
    mapped: dict[int, str] = {}
    unknown = []
    exact = 0
    for name in joints:
        key = _normalise(name)
        j = rig.keys.get(key)
        if j is None or j in mapped:  # a second name for a joint already taken is unknown
            unknown.append(name)
        else:
            mapped[j] = name
            exact += key == _normalise(rig.names[j])
    hinted = rig.name == "mixamo" and any(n.lower().startswith("mixamorig") for n in joints)
    return _Match(rig, joints, mapped, tuple(unknown), exact, hinted)


def _build(m: _Match) -> Skeleton:
    rig = m.rig
    spaces = {n.rsplit(":", 1)[0] for n in m.mapped.values() if ":" in n}
    prefix = spaces.pop() + ":" if len(spaces) == 1 and all(
        ":" in n for n in m.mapped.values()) else ""
    names, channels, orders = [], [], []
    for j, canonical in enumerate(rig.names):
        joint = m.mapped.get(j)
        names.append(prefix + canonical if joint is None else joint)
        dofs = m.joints.get(joint, []) if joint is not None else []
        chans, order = _joint_channels(dofs, rig.extrinsic)
        channels.append(chans)
        orders.append(order)
    parents = list(rig.parents)
    offsets = list(rig.offsets)
    axes = list(rig.axes)
    # Joints the rig lacks keep their channels on zero-length leaves of the root: the skeleton
    # then drives every channel, and nothing is made up about where those joints are.
    for joint in m.unknown:
        chans, order = _joint_channels(m.joints[joint], rig.extrinsic)
        names.append(joint)
        parents.append(0)
        offsets.append(np.zeros(3))
        axes.append(np.eye(3))
        channels.append(chans)
        orders.append(order)
    return Skeleton(tuple(names), tuple(parents), np.array(offsets), tuple(channels),
                    tuple(orders), np.array(axes))


def _joint_channels(dofs: Sequence[str], extrinsic: bool) -> tuple[tuple[str, ...], str]:
    """A joint's channels and rotation order from the dofs a motion has, in its order."""
    if extrinsic:  # ASF: the rig's order, tx ty tz then rx ry rz, over the dofs present
        chans = tuple(d for d in DOFS if d in dofs)
        return chans, "".join(d[1] for d in chans if d in ROTATION_DOFS)
    chans = tuple(dofs)
    return chans, "".join(d[1].upper() for d in chans if d in ROTATION_DOFS)


def _rig_names(rig: str) -> list[str]:
    if rig == "auto":
        return list(RIGS)
    if rig == "none":
        return []
    if rig not in _RIGS:
        raise ParameterError(f"unknown rig {rig!r}; expected 'auto', 'none' or one of "
                             f"{list(RIGS)}.")
    return [rig]


def standard_skeleton(channels: Sequence[str], *, rig: str = "auto"
                      ) -> tuple[str, Skeleton] | None:
    """The standard skeleton of the rig whose joint names the channels follow.

    The skeleton has the rig's whole joint tree, so forward kinematics works with only a few
    of its joints in the motion: joints without channels keep their rest rotation. Matched
    joints are named as in the motion, the others as in the rig; joints the rig lacks become
    zero-length leaves of the root. Every channel is one of the skeleton's and it has no
    others (``set(skeleton.channel_names()) == set(channels)``); their order is free, as
    forward kinematics takes channels by name.

    Args:
        channels: motion channel names, ``"<joint>.<dof>"`` with a dof of
            :data:`core.skeleton.DOFS`.
        rig: ``"auto"`` to try every rig of :data:`RIGS`, a rig's name to try only it, or
            ``"none"``.

    Returns:
        ``(rig name, skeleton)``, or None when no rig matches (or a channel is not
        ``<joint>.<dof>``).
    """
    tried = _rig_names(rig)
    joints = _split(channels)
    if not joints:
        return None
    best: _Match | None = None
    for name in tried:
        m = _match(_RIGS[name], joints)
        if m.ok and (best is None or m.rank > best.rank):
            best = m
    return None if best is None else (best.rig.name, _build(best))


def with_standard_skeleton(motion: Motion, *, rig: str = "auto") -> Motion:
    """The motion with its rig's standard skeleton (:func:`standard_skeleton`) attached.

    Channel values, names, their order and the frame rate are kept.

    Args:
        motion: any motion; one with a skeleton is returned as it is.
        rig: ``"auto"`` (the motion is returned as it is when no rig matches), a rig of
            :data:`RIGS` (a DataError when the motion does not follow it) or ``"none"``.
    """
    if motion.skeleton is not None:
        return motion
    found = standard_skeleton(motion.channels, rig=rig)
    if found is None:
        if rig not in ("auto", "none"):
            raise DataError(_mismatch(motion.channels, rig))
        return motion
    return Motion(motion.values, motion.channels, motion.fps, found[1])


def _mismatch(channels: Sequence[str], rig: str) -> str:
    joints = _split(channels)
    if joints is None:
        bad = [c for c in channels if not str(c).rpartition(".")[0]
               or str(c).rpartition(".")[2] not in DOFS]
        return (f"the {rig} rig needs channels '<joint>.<dof>' with a dof of {list(DOFS)}; "
                f"got {bad[:5]}.")
    if not joints:
        return f"the {rig} rig needs channels; the motion has none."
    m = _match(_RIGS[rig], joints)
    return (f"the motion does not follow the {rig} rig: {len(m.mapped)} of {len(m.joints)} "
            f"joints ({m.share:.0%}) are its joints, expected at least {MIN_SHARE:.0%} and "
            f"one on each leg and arm (missing: {m.missing_limbs or 'none'}); not its joints: "
            f"{list(m.unknown[:8])}.")


def rig_skeleton(rig: str) -> Skeleton:
    """A rig's whole skeleton at rest, every joint but the end sites with its channels.

    CMU joints have their AMC dofs (the root ``tx ty tz rx ry rz``); the BVH-style rigs give
    the root ``tx ty tz`` and every joint with children rotations in ZXY order.

    Args:
        rig: one of :data:`RIGS`.
    """
    if rig not in _RIGS:
        raise ParameterError(f"unknown rig {rig!r}; expected one of {list(RIGS)}.")
    r = _RIGS[rig]
    orders = ["".join(d[1] if r.extrinsic else d[1].upper() for d in dofs
                      if d in ROTATION_DOFS) for dofs in r.dofs]
    return Skeleton(r.names, r.parents, r.offsets, r.dofs, tuple(orders), r.axes)
