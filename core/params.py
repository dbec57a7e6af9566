"""Parameter tables of p2v's use cases: each parameter declared once, with its default,
unit, constraint and help text.

A table is a frozen dataclass validated on construction. The command line's flags
(``app/cli.py``) and the HTTP request models (``app/schemas.py``) are generated from the
tables, so a parameter has one name and one default everywhere, and a bad value is
refused at either door with the same message.

Examples:
    >>> DeriveParams(n_neighbors=7).n_neighbors
    7
    >>> DeriveParams.from_options({"k": 7, "gap": None}).n_neighbors  # an old name; None: default
    7
    >>> CaptureParams(resolution=130)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    core.errors.ParameterError: The 'resolution' parameter of capture must be ... Got 130 instead.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from core._validation import Interval, Options, validate_params
from core.errors import ParameterError
from core.horizon import Horizon

__all__ = ["Spec", "ParamTable", "DeriveParams", "CaptureParams", "CarveParams",
           "SynthesisParams", "ClassifyParams", "PredictParams", "param"]

CLI = "cli"
HTTP = "http"


@dataclass(frozen=True)
class Spec:
    """What the doors need to know of one parameter."""

    name: str
    default: Any
    constraints: tuple[Any, ...]
    """Accepted values (:mod:`core._validation` constraints); any one accepting suffices."""
    help: str
    unit: str | None
    """Unit of the value, e.g. ``"s"``; None for counts and choices."""
    aliases: tuple[str, ...]
    """Older names still accepted (hidden on the command line)."""
    doors: frozenset[str]
    """Where the parameter is offered: ``"cli"``, ``"http"``."""

    @property
    def kind(self) -> str:
        """``"bool"``, ``"int"``, ``"float"``, ``"choice"``, ``"names"``, ``"parsed"`` (a
        value type read from text or a number, such as :class:`~core.horizon.Horizon`) or
        ``"str"``."""
        if isinstance(self.default, bool):
            return "bool"
        if self.parsed_type is not None:
            return "parsed"
        for c in self.constraints:
            if isinstance(c, Options):
                return "choice"
            if isinstance(c, Interval):
                return "int" if c.kind == "int" else "float"
            if c in (list, tuple):
                return "names"
        return "str"

    @property
    def parsed_type(self) -> Any:
        """The value type whose ``parse`` reads the parameter from text or a number (a
        constraint that is a class with ``parse``), or None."""
        return _parsed_type(self.constraints)

    @property
    def choices(self) -> tuple[Any, ...]:
        """The values of an ``Options`` constraint (empty for other kinds)."""
        for c in self.constraints:
            if isinstance(c, Options):
                return tuple(c.values)
        return ()

    def describe(self) -> str:
        """The help text with the unit and the default, as ``--help`` and /docs show it."""
        unit = f" [{self.unit}]" if self.unit else ""
        if self.kind == "bool" or self.default is None:  # the help says what None means
            return f"{self.help}{unit}"
        default = f"{self.default:g}" if isinstance(self.default, float) else self.default
        return f"{self.help}{unit} (default {default})"


def _parsed_type(constraints: Sequence[Any]) -> Any:
    for c in constraints:
        if isinstance(c, type) and callable(getattr(c, "parse", None)):
            return c
    return None


def param(default: Any, *constraints: Any, help: str, unit: str | None = None,
          aliases: Sequence[str] = (), doors: Sequence[str] = (CLI, HTTP)) -> Any:
    """A table field: its default, the constraints it must meet, its help text and unit,
    the older names it is still known by and the doors (``"cli"``, ``"http"``) it is
    offered at."""
    return field(default=default, metadata={
        "constraints": tuple(constraints), "help": help, "unit": unit,
        "aliases": tuple(aliases), "doors": frozenset(doors)})


@dataclass(frozen=True)
class ParamTable:
    """Base of the parameter tables: validation on construction, specs for the doors."""

    OWNER: ClassVar[str] = "p2v"
    """Who the parameters are "of" in error messages."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, str) and tuple in f.metadata["constraints"]:
                # Names given as one comma-separated string (the command line, a form).
                value = tuple(c.strip() for c in value.split(",") if c.strip())
            elif isinstance(value, list):
                value = tuple(value)
            kind = _parsed_type(f.metadata["constraints"])
            if kind is not None and value is not None and not isinstance(value, kind):
                value = kind.parse(value)  # its message says which forms it takes
            object.__setattr__(self, f.name, value)
        validate_params(self.OWNER, self.constraints(), self.to_dict())

    @classmethod
    def specs(cls) -> tuple[Spec, ...]:
        """Every parameter, in declaration order."""
        return tuple(Spec(f.name, f.default, f.metadata["constraints"], f.metadata["help"],
                          f.metadata["unit"], f.metadata["aliases"], f.metadata["doors"])
                     for f in dataclasses.fields(cls))

    @classmethod
    def constraints(cls) -> dict[str, list[Any]]:
        """name -> accepted values, the table of :func:`core._validation.validate_params`."""
        return {s.name: list(s.constraints) for s in cls.specs()}

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        return {s.name: s.default for s in cls.specs()}

    @classmethod
    def from_options(cls, options: Mapping[str, Any], *, door: str | None = None
                     ) -> ParamTable:
        """The table from a mapping of options: None takes the default, an older name
        stands for its parameter; an unknown name (or one not offered at ``door``) is a
        :class:`~core.errors.ParameterError` listing the known ones."""
        specs = cls.specs()
        known = {s.name: s for s in specs if door is None or door in s.doors}
        alias = {a: s.name for s in known.values() for a in s.aliases}
        values: dict[str, Any] = {}
        for key, value in options.items():
            name = alias.get(key, key)
            if name not in known:
                raise ParameterError(f"{cls.OWNER} has no parameter {key!r}. Parameters: "
                                     f"{sorted(known)}.")
            if value is not None:
                values[name] = value
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def changed(self) -> dict[str, Any]:
        """The parameters that differ from their defaults."""
        return {k: v for k, v in self.to_dict().items() if v != self.defaults()[k]}


def _resolution(default: int = 128) -> Any:
    return param(default, Interval("int", 16, 512, step=4), help="voxels along the longest "
                 "side of the capture volume (carving refines 4x4x4 blocks)")


@dataclass(frozen=True)
class DeriveParams(ParamTable):
    """Parameters of a derivation (:class:`~core.vocab.derive.VocabularyLearner`, which
    explains each one). Defaults chosen by leave-one-group-out on the development suite."""

    OWNER: ClassVar[str] = "VocabularyLearner"

    method: str = param("auto", Options(("auto", "kcs", "angles", "zfunction")),
                        help="segmentation (auto: KCS with a skeleton, else KCS on groups of "
                        "channels that move together: angles)")
    # Bounded above so that a typo cannot ask for terabytes (S x n x d floats).
    n_samples: int = param(50, Interval("int", 2, 2000), aliases=("n",),
                           help="frames per normalised segment")
    n_neighbors: int = param(5, Interval("int", 1, None), aliases=("k",),
                             help="ST-Isomap neighbours")
    c_ctn: float = param(10.0, Interval("real", 1, None),
                         help="common temporal neighbour factor")
    c_atn: float = param(50.0, Interval("real", 1, None),
                         help="adjacent temporal neighbour factor at the behaviour level")
    c_offset: float = param(1.0, Interval("real", 0, None),
                            help="offset of non-spatial temporal neighbours (median neighbour "
                            "distances)")
    ctn_support: int = param(2, Interval("int", 0, None),
                             help="spatial neighbours a pair of common temporal neighbours "
                             "must share (0: the published relation)")
    gap: float = param(0.5, Interval("real", 0, None, open_low=True),
                       help="sweep-and-prune gap in median neighbour distances")
    threshold: float | None = param(None, None, Interval("real", 0, None, open_low=True),
                                    help="absolute sweep-and-prune threshold (embedding "
                                    "units; overrides gap)")
    n_components: int = param(6, Interval("int", 1, None),
                              help="embedding dimensions at both levels")
    min_run_s: float = param(2.0, Interval("real", 0, None), unit="s", aliases=("min_run",),
                             help="shortest behaviour run")
    refine_s: float = param(0.5, Interval("real", 0, None), unit="s", aliases=("refine",),
                            help="how far behaviour boundaries may move to the best frame")
    # The entry movement's length, chosen by leave-one-group-out on the development suite
    # (core.vocab.behaviors.ENTRY_S).
    entry_s: float = param(1.0, Interval("real", 0, None), unit="s", aliases=("entry",),
                           help="a behaviour starts where frames resembling neither "
                           "neighbour begin, when they last at least this long (sitting "
                           "down, standing up); 0: off")
    min_len_s: float = param(0.2, Interval("real", 0, None, open_low=True), unit="s",
                             help="shortest segment")
    max_len_s: float = param(1.5, Interval("real", 0, None, open_low=True), unit="s",
                             help="longest segment KCS cuts")
    smooth_s: float = param(1 / 15, Interval("real", 0, None), unit="s",
                            help="KCS smooths the limb centroids over this long before it "
                            "looks for the ends of swings")
    max_shift_s: float = param(0.1, Interval("real", 0, None), unit="s",
                               aliases=("max_shift",),
                               help="segments are compared with their ends moved by up to "
                               "this much, the closest fit counting (0: as cut, as published)")
    channels: tuple[str, ...] | None = param(None, None, list, tuple,
                                             help="comma-separated channel names or patterns "
                                             "(default: every joint angle plus "
                                             "root.pitch,root.roll)")
    behaviors: str = param("windows", Options(("windows", "meta")),
                           help="behaviours from windowed posture statistics, or the "
                           "published meta-level spatio-temporal Isomap of the primitive "
                           "sequence")
    window_s: float = param(1.0, Interval("real", 0, None, open_low=True), unit="s",
                            help="windows: half-width of the windows behaviours are "
                            "described by")
    parsimony: float = param(1.0, Interval("real", 0, 1),
                             help="windows: the number of behaviours is the smallest whose "
                             "silhouette reaches this share of the best one's")
    max_behaviors: int = param(10, Interval("int", 1, None),
                               help="windows: most behaviours considered")
    share: float = param(1.0, Interval("real", 0, 1),
                         help="windows: behaviours whose primitive histograms overlap this "
                         "much (Bhattacharyya coefficient) are one; 1 joins none")
    extent_weight: float = param(0.5, Interval("real", 0, None),
                                 help="windows: a channel counts in proportion to the body "
                                 "beyond its joint up to this share of the median joint's; "
                                 "0 counts all alike")
    min_instances: int = param(3, Interval("int", 1, None),
                               help="windows: a primitive is performed at least this often; "
                               "rarer groups join the nearest primitive or stay unassigned")
    n_jobs: int = param(1, Interval("int", -1, None), aliases=("jobs",), doors=(CLI,),
                        help="processes for geodesic searches (-1: one per core)")
    # 1 GB holds the all-pairs distances of about 1000 segments (ten minutes of motion);
    # longer motions take landmark MDS (core.vocab.landmarks), whose blocks it also bounds.
    memory_mb: float = param(1024.0, Interval("real", 16, None), unit="MB",
                             help="memory for the segment distances: all pairs when they "
                             "fit, else the distances to a few hundred landmark segments, "
                             "in blocks of this size")
    large: str = param("landmarks", Options(("landmarks", "index")),
                       help="segments compared above memory_mb: 'landmarks' (landmark MDS, "
                       "the same points as below it) or 'index' (each segment's nearest by "
                       "candidate pairs)")


@dataclass(frozen=True)
class CaptureParams(ParamTable):
    """Parameters of a markerless capture (:func:`core.capture.pipeline.capture`)."""

    OWNER: ClassVar[str] = "capture"

    resolution: int = _resolution()
    jobs: int = param(1, Interval("int", 1, 64),
                      help="processes for the per-frame stages")
    # core.capture.reapply.SMOOTH_S (a test holds them equal; imported, it would load all
    # of core.capture, OpenCV included, for every command line).
    smooth_s: float = param(0.05, Interval("real", 0, None), unit="s", aliases=("smooth",),
                            help="low-pass the joint positions over time with a Gaussian this "
                            "wide before fitting angles (0: none)")
    track: bool = param(False, Options((False, True)),
                        help="follow a chain a frame lacks from the frames around it into "
                        "that frame's skeleton curve before interpolating it")
    refine: bool = param(True, Options((False, True)),
                         help="a frame whose reading failed has the common model fitted to "
                         "its volume, tracked from the frame before (on by default; off: "
                         "its chains are interpolated from the frames around it)")


@dataclass(frozen=True)
class CarveParams(ParamTable):
    """Parameters of voxel carving (:class:`core.capture.carve.Carver`)."""

    OWNER: ClassVar[str] = "carve"

    resolution: int = _resolution()
    tolerance: int = param(0, Interval("int", 0, None),
                           help="cameras that may reject a voxel without carving it")


@dataclass(frozen=True)
class SynthesisParams(ParamTable):
    """Parameters of a synthesis from a vocabulary's forward models."""

    OWNER: ClassVar[str] = "synthesize"

    frames: int | None = param(None, None, Interval("int", 1, 1_000_000),
                               help="frame limit (default: three typical lengths of a "
                               "primitive, two passes of a behaviour)")
    seed: int | None = param(None, None, Interval("int", 0, 2**63 - 1),
                             help="a behaviour's transitions are sampled with this seed "
                             "(without one, the most likely next primitive is taken)")


@dataclass(frozen=True)
class PredictParams(ParamTable):
    """Parameters of a prediction report (``p2v predict``)."""

    OWNER: ClassVar[str] = "predict"

    horizon: Horizon = param(Horizon(10, "frames"), Horizon,
                             help="how far ahead: frames (10), or seconds at the motion's "
                             "rate (0.5s)")


@dataclass(frozen=True)
class ClassifyParams(ParamTable):
    """Parameters of a classification of observed motion (``p2v classify``)."""

    OWNER: ClassVar[str] = "classify"

    method: str = param("window", Options(("window", "kalman")),
                        help="window: prediction errors over a sliding window; kalman: each "
                        "primitive's Kalman filter, frame by frame")
