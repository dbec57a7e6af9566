"""A joint tree with per-joint channels, and forward kinematics to world positions."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.errors import DataError

__all__ = ["Skeleton", "DOFS", "TRANSLATION_DOFS", "ROTATION_DOFS"]

TRANSLATION_DOFS = ("tx", "ty", "tz")
ROTATION_DOFS = ("rx", "ry", "rz")
DOFS = TRANSLATION_DOFS + ROTATION_DOFS


def _frozen(a: npt.ArrayLike, shape_tail: tuple[int, ...], what: str) -> npt.NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)  # a copy: the caller's array stays theirs
    if arr.shape[1:] != shape_tail:
        raise DataError(f"{what} must have shape (J, {', '.join(map(str, shape_tail))}); "
                        f"got {arr.shape}.")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A kinematic tree. Joints are listed parents first.

    World position of joint j (column vectors, parent p):

    .. math::
        R_j = R_p \\, C_j \\, M_j(\\theta_j) \\, C_j^\\top, \\qquad
        x_j = x_p + R_p \\, (o_j + t_j)

    with :math:`M_j` the Euler rotation of the joint's rotation channels in ``rotation_orders[j]``
    (scipy convention: upper case intrinsic as in BVH, lower case extrinsic as in ASF),
    :math:`C_j` its rest axes (identity for BVH), :math:`o_j` its offset and :math:`t_j` its
    translation channels.
    """

    names: tuple[str, ...]
    """Joint names, unique; end sites are joints without channels."""
    parents: tuple[int, ...]
    """Parent index of each joint, -1 for the root; always smaller than the joint's own index."""
    offsets: npt.NDArray[np.float64]
    """(J, 3) float64, joint position in its parent's frame at rest, metres."""
    channels: tuple[tuple[str, ...], ...]
    """Per joint, its degrees of freedom in file order, each one of :data:`DOFS`."""
    rotation_orders: tuple[str, ...]
    """Per joint, scipy Euler sequence over its rotation channels ('' when it has none)."""
    axes: npt.NDArray[np.float64] = field(default=None)  # type: ignore[arg-type]
    """(J, 3, 3) float64, rest orientation C of each joint's rotation axes (ASF ``axis``)."""

    def __post_init__(self) -> None:
        n = len(self.names)
        object.__setattr__(self, "names", tuple(str(s) for s in self.names))
        object.__setattr__(self, "parents", tuple(int(p) for p in self.parents))
        object.__setattr__(self, "channels", tuple(tuple(c) for c in self.channels))
        object.__setattr__(self, "rotation_orders", tuple(self.rotation_orders))
        object.__setattr__(self, "offsets", _frozen(self.offsets, (3,), "offsets"))
        axes = np.broadcast_to(np.eye(3), (n, 3, 3)) if self.axes is None else self.axes
        object.__setattr__(self, "axes", _frozen(axes, (3, 3), "axes"))
        if not (len(self.parents) == len(self.offsets) == len(self.channels)
                == len(self.rotation_orders) == len(self.axes) == n):
            raise DataError("Skeleton fields must all have one entry per joint "
                            f"({n} names were given).")
        if len(set(self.names)) != n:
            dup = sorted(s for s, k in Counter(self.names).items() if k > 1)
            raise DataError(f"Skeleton joint names must be unique; repeated: {dup}.")
        for j, p in enumerate(self.parents):
            if not (p == -1 and j == 0) and not (0 <= p < j):
                raise DataError(f"Joint {self.names[j]!r} has parent index {p}; joints must be "
                                "listed parents first with a single root at index 0.")
        for j, (chans, order) in enumerate(zip(self.channels, self.rotation_orders, strict=True)):
            bad = [c for c in chans if c not in DOFS]
            if bad:
                raise DataError(f"Joint {self.names[j]!r} has unknown channels {bad}; "
                                f"expected some of {list(DOFS)}.")
            rot = sorted(c[1] for c in chans if c in ROTATION_DOFS)
            if sorted(order.lower()) != rot or (order and not (order.isupper()
                                                               or order.islower())):
                raise DataError(f"Joint {self.names[j]!r}: rotation order {order!r} does not "
                                f"match its rotation channels {rot}.")

    # -- names ---------------------------------------------------------------------------
    def _lookups(self) -> tuple[dict[str, int], tuple[tuple[int, ...], ...]]:
        # Joint index by name and children by joint, built on first use and kept, so that
        # walking the tree stays linear in its size (a search of ``names`` or ``parents``
        # per joint is quadratic: minutes at 30,000 joints).
        found = self.__dict__.get("_lookup")
        if found is None:
            kids: list[list[int]] = [[] for _ in self.names]
            for j, p in enumerate(self.parents):
                if p >= 0:
                    kids[p].append(j)
            found = ({s: j for j, s in enumerate(self.names)}, tuple(tuple(k) for k in kids))
            object.__setattr__(self, "_lookup", found)
        return found

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of joint ``name``; the error lists the joints there are."""
        try:
            j = self._lookups()[0].get(name)
        except TypeError:  # an unhashable name is no joint's name either
            j = None
        if j is None:
            raise DataError(f"Joint {name!r} not in skeleton. Available: "
                            f"{list(self.names)}")
        return j

    def channel_names(self) -> tuple[str, ...]:
        """Motion channel names of this skeleton, ``"<joint>.<dof>"``, in file order."""
        return tuple(f"{n}.{c}" for n, chans in zip(self.names, self.channels, strict=True)
                     for c in chans)

    def children(self, j: int) -> list[int]:
        """Indices of joint ``j``'s children, in index order (a new list)."""
        if 0 <= j < self.n_joints:
            return list(self._lookups()[1][j])
        # What a search of ``parents`` for ``j`` finds: the root for -1, nothing otherwise.
        return [0] if j == -1 and self.n_joints else []

    # -- kinematics ----------------------------------------------------------------------
    def local_transforms(self, values: npt.ArrayLike, channels: Sequence[str]
                         ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Local rotations and translations of every joint.

        Args:
            values: (T, D) channel values; rotations in radians, translations in metres.
            channels: the D channel names; channels this skeleton lacks are ignored and
                channels it has but ``channels`` lacks count as 0.

        Returns:
            ``R_parent_joint`` (T, J, 3, 3) and ``t_parent_joint`` (T, J, 3) in metres.
        """
        vals = np.asarray(values, dtype=np.float64)
        if vals.ndim == 1:
            vals = vals[None]
        n_frames = vals.shape[0]
        if vals.ndim != 2 or vals.shape[1] != len(channels):
            raise DataError(f"values have shape {vals.shape} but {len(channels)} channel names "
                            "were given; expected (T, D) with D names.")
        col = {c: i for i, c in enumerate(channels)}

        def get(name: str) -> npt.NDArray[np.float64]:
            i = col.get(name)
            return vals[:, i] if i is not None else np.zeros(n_frames)

        rot = np.empty((n_frames, self.n_joints, 3, 3))
        trans = np.broadcast_to(self.offsets, (n_frames, self.n_joints, 3)).copy()
        for j, name in enumerate(self.names):
            rot[:, j] = self._rotation(j, get, n_frames)
            for k, d in enumerate(TRANSLATION_DOFS):
                if d in self.channels[j]:
                    trans[:, j, k] += get(f"{name}.{d}")
        return rot, trans

    def local_rotation(self, values: npt.ArrayLike, channels: Sequence[str], joint: int = 0
                       ) -> npt.NDArray[np.float64]:
        """(T, 3, 3) ``R_parent_joint`` of one joint, as :meth:`local_transforms` gives it
        (the root's tilt needs no other joint's)."""
        vals = np.asarray(values, dtype=np.float64).reshape(-1, len(channels))
        col = {c: i for i, c in enumerate(channels)}

        def get(name: str) -> npt.NDArray[np.float64]:
            i = col.get(name)
            return vals[:, i] if i is not None else np.zeros(len(vals))

        return self._rotation(joint, get, len(vals))

    def _rotation(self, j: int, get: Callable[[str], npt.NDArray[np.float64]],
                  n_frames: int) -> npt.NDArray[np.float64]:
        order = self.rotation_orders[j]
        if not order:
            return np.broadcast_to(np.eye(3), (n_frames, 3, 3))
        angles = np.stack([get(f"{self.names[j]}.r{a.lower()}") for a in order], axis=1)
        m = Rotation.from_euler(order, angles).as_matrix()  # (T, 3, 3)
        c = self.axes[j]
        ret: npt.NDArray[np.float64] = c @ m @ c.T
        return ret

    def forward_kinematics(self, values: npt.ArrayLike, channels: Sequence[str],
                           *, return_rotations: bool = False) -> Any:
        """World joint positions for every frame.

        Args:
            values: (T, D) channel values; rotations in radians, translations in metres.
            channels: the D channel names.
            return_rotations: also return the world rotations.

        Returns:
            ``positions`` (T, J, 3) float64, world frame, metres; with ``return_rotations`` also
            ``R_world_joint`` (T, J, 3, 3).
        """
        rot, trans = self.local_transforms(values, channels)
        world_r = np.empty_like(rot)
        world_p = np.empty_like(trans)
        for j, p in enumerate(self.parents):
            if p < 0:
                world_r[:, j] = rot[:, j]
                world_p[:, j] = trans[:, j]
            else:
                world_r[:, j] = world_r[:, p] @ rot[:, j]
                world_p[:, j] = world_p[:, p] + np.einsum("tab,tb->ta", world_r[:, p],
                                                          trans[:, j])
        return (world_p, world_r) if return_rotations else world_p

    def rest_positions(self) -> npt.NDArray[np.float64]:
        """(J, 3) float64 joint positions with every channel at 0, metres."""
        ret: npt.NDArray[np.float64] = self.forward_kinematics(np.zeros((1, 0)), ())[0]
        return ret

    # -- conversion ----------------------------------------------------------------------
    def to_intrinsic(self, values: npt.ArrayLike, channels: Sequence[str], order: str = "ZYX",
                     ) -> tuple[Skeleton, npt.NDArray[np.float64]]:
        """The same motion on a BVH-style skeleton: identity axes, intrinsic Euler channels.

        Every joint that is not an end site gets three rotation channels in ``order``;
        translation channels are kept. Joint positions are unchanged.

        Returns:
            The new skeleton and its (T, D') channel values (radians, metres).
        """
        rot, trans = self.local_transforms(values, channels)
        n_frames = rot.shape[0]
        vals = np.asarray(values, dtype=np.float64).reshape(n_frames, -1)
        col = {c: i for i, c in enumerate(channels)}
        new_channels: list[tuple[str, ...]] = []
        new_orders: list[str] = []
        columns: list[npt.NDArray[np.float64]] = []
        for j, name in enumerate(self.names):
            is_end = not self.channels[j] and not self.children(j)
            tdofs = tuple(d for d in TRANSLATION_DOFS if d in self.channels[j])
            for d in tdofs:
                i = col.get(f"{name}.{d}")
                columns.append(vals[:, i] if i is not None else np.zeros(n_frames))
            if is_end:
                new_channels.append(tdofs)
                new_orders.append("")
                continue
            angles = Rotation.from_matrix(rot[:, j]).as_euler(order)  # (T, 3)
            columns.extend(angles.T)
            new_channels.append(tdofs + tuple(f"r{a.lower()}" for a in order))
            new_orders.append(order)
        sk = Skeleton(self.names, self.parents, self.offsets, tuple(new_channels),
                      tuple(new_orders))
        out = np.stack(columns, axis=1) if columns else np.zeros((n_frames, 0))
        return sk, out

    def scaled(self, factor: float) -> Skeleton:
        """The same tree with offsets multiplied by ``factor`` (a unit change)."""
        return Skeleton(self.names, self.parents, self.offsets * factor, self.channels,
                        self.rotation_orders, self.axes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Skeleton):
            return NotImplemented
        return (self.names == other.names and self.parents == other.parents
                and self.channels == other.channels
                and self.rotation_orders == other.rotation_orders
                and np.array_equal(self.offsets, other.offsets)
                and np.array_equal(self.axes, other.axes))

    __hash__ = None  # type: ignore[assignment]
