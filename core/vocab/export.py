"""Vocabulary postures back to a motion over the source skeleton (for BVH and the viewer)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.motion import Motion
from core.vocab.features import ROTATION_VECTOR_DOFS, TILT_ORDERS, rotation_vector_joints
from core.vocab.vocabulary import Vocabulary

__all__ = ["to_motion"]


def to_motion(values: npt.ArrayLike, vocab: Vocabulary) -> Motion:
    """A motion over the vocabulary's source skeleton from (F, d) vocabulary postures.

    Joint angles are copied; rotation vectors (``<joint>.vx/vy/vz``) become the joint's
    Euler angles again, unwrapped over time; ``root.pitch`` and ``root.roll`` become the
    root's rotation with no heading (about the up axis the vocabulary was derived with);
    the root stands still at the performer's median height. Without a skeleton the motion
    keeps the vocabulary's own channels.
    """
    v = np.atleast_2d(np.asarray(values, dtype=np.float64))
    if vocab.skeleton is None:
        return Motion(v, vocab.channels, vocab.fps)
    sk = vocab.skeleton
    names = sk.channel_names()
    col = {c: i for i, c in enumerate(vocab.channels)}
    out = np.zeros((len(v), len(names)))
    for j, c in enumerate(names):
        if c in col:
            out[:, j] = v[:, col[c]]

    def set_euler(joint: str, order: str, angles: npt.NDArray[np.float64]) -> None:
        for k, a in enumerate(order):
            name = f"{joint}.r{a.lower()}"
            if name in names:
                out[:, names.index(name)] = angles[:, k]

    for joint in rotation_vector_joints(vocab.channels):
        order = sk.rotation_orders[sk.index(joint)]
        vec = v[:, [col[f"{joint}.{d}"] for d in ROTATION_VECTOR_DOFS]]
        set_euler(joint, order, np.unwrap(Rotation.from_rotvec(vec).as_euler(order), axis=0))
    root = sk.names[0]
    if "root.pitch" in col and sk.rotation_orders[0]:
        order = sk.rotation_orders[0]
        seq = TILT_ORDERS[vocab.params.get("up_axis", "y")]
        tilt = Rotation.from_euler(seq, np.stack([np.zeros(len(v)), v[:, col["root.pitch"]],
                                                    v[:, col["root.roll"]]], axis=1))
        c_axes = sk.axes[0]
        local = np.einsum("ab,tbc,cd->tad", c_axes.T, tilt.as_matrix(), c_axes)
        set_euler(root, order, Rotation.from_matrix(local).as_euler(order))
    if vocab.root_position is not None:
        for k, axis in enumerate(("tx", "ty", "tz")):
            name = f"{root}.{axis}"
            if name in names:
                out[:, names.index(name)] = vocab.root_position[k]
    return Motion(out, names, vocab.fps, sk)
