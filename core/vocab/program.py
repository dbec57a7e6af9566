"""Skill programs: a line of text that says which primitives and behaviours to perform.

A program is steps separated by ``;`` (or new lines)::

    walk x3; kick(at=0.8,0); P2; "behaviour B" x2   # a comment

A step names a primitive or a behaviour of the vocabulary by

- its **name**, as a person gave it in the viewer or p2v did (``primitive C``): one or more
  words, matched exactly and then ignoring case; quote a name (``"x2 walk"``) to have it
  read literally;
- its **id**, spelt as the viewer shows it: ``P3`` for primitive 3, ``B1`` for behaviour 1
  (upper or lower case; ``p2v derive`` lists the numbers under "primitives" and
  "behaviours"). An id always means the id, even where a primitive
  happens to be named "P3"; quote the name to mean the name.

After the name, ``(at=U1,U2,...)`` sets a primitive's adverbs (coordinates on its principal
axes in standard deviations, :mod:`core.vocab.adverbs`), and ``xN`` (or ``*N``) repeats the
step N times. A behaviour performs its primitive sequence once per repetition.

Steps are joined by the flow fields, not by blending: from where the previous step ended,
the next primitive's field at phase 0 pulls the posture towards its samples' starts, at
most :data:`APPROACH_SPEED` paces (median steps) of the slower primitive a frame (and of
the vocabulary's median pace) (accelerating from the speed the previous
step ended with), until it is within :data:`JOIN_STEPS` paces of one of them or of
the weighted mean of the nearest; from there
the field is integrated as :meth:`~core.vocab.forward.ForwardModels.synthesize` does, from
phase 0 to the end region, entered at the speed the motion arrived with and speeding up to
the field's pace by :data:`APPROACH_ACCEL` of the primitive's pace a frame (86_01's C starts
fast: entered at its own pace, its first step was 3.5 median steps of a program, the
largest switch step of 200 programs over the demo vocabulary; eased in, 2.3). A step
whose start the approach does not reach within ``max_transition`` frames is *unreachable*,
and :class:`UnreachableStep` names it.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from core._validation import check_is_fitted
from core.errors import DataError, ParameterError
from core.vocab.adverbs import AdverbSpace
from core.vocab.flow import FlowField
from core.vocab.forward import ForwardModels
from core.vocab.synthesis import END_PHASE, run_primitive
from core.vocab.vocabulary import Vocabulary

__all__ = ["ProgramError", "ProgramSyntaxError", "UnreachableStep", "StepSpec", "Program",
           "Step", "Performance", "parse_program", "resolve_program", "perform",
           "APPROACH_SPEED", "APPROACH_ACCEL", "JOIN_STEPS", "END_PHASE", "MAX_REPEAT",
           "MAX_STEPS"]

APPROACH_SPEED = 2.0
"""Fastest transition, in paces of the slower of the two primitives and of the vocabulary's
median pace (a primitive's pace: the median step of the mean of its sampled trajectories).
1.5 made transitions longer and the largest switch step 4.0 median steps on 80 programs
over the demo vocabulary; 2.0, 3.5."""
APPROACH_ACCEL = 0.25
"""How much faster a transition may get each frame, in paces (and a primitive entered
slower than its own pace, in its paces)."""
JOIN_STEPS = 0.5
"""A transition has joined the next primitive within this many of its paces of the start
of its sampled trajectories (or of the weighted mean of the nearest starts). Approaching
the primitive's mean start posture instead made transitions longer and the largest switch
step of 200 programs over the demo vocabulary 5.3 median steps (3.5 with the nearest)."""
MAX_REPEAT = 1000
"""Most repetitions of one step."""
MAX_STEPS = 1000
"""Most steps in one program."""


class ProgramError(DataError):
    """A skill program cannot be run as written."""


class ProgramSyntaxError(ProgramError):
    """A program does not follow the grammar.

    Args:
        message: what was wrong.
        column: 1-based column of the offending text within its line.
        expected: what the parser expected there.
        line: 1-based line, for a program of several lines (None: one line).
    """

    def __init__(self, message: str, *, column: int, expected: str,
                 line: int | None = None) -> None:
        self.column = int(column)
        self.line = line
        self.expected = expected
        super().__init__(f"{_where(line, column)}: {message}")


def _where(line: int | None, column: int) -> str:
    return f"column {column}" if line is None else f"line {line}, column {column}"


class UnreachableStep(ProgramError):
    """A step's start cannot be reached from where the previous step ended.

    Args:
        message: what was wrong.
        step: 0-based index of the step in the program.
    """

    def __init__(self, message: str, *, step: int) -> None:
        self.step = int(step)
        super().__init__(message)


# -- parsing -------------------------------------------------------------------------------------
_TOKEN = re.compile(r"""
    (?P<space>[ \t\r]+)
  | (?P<comment>\#[^\n]*)
  | (?P<sep>[;\n])
  | (?P<string>"[^"\n]*"|'[^'\n]*')
  | (?P<number>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<word>[^\W\d][\w.\-]*)
  | (?P<punct>[(),=*×])
""", re.VERBOSE)
_ID = re.compile(r"([PpBb])(\d{1,9})")
_REPEAT = re.compile(r"[x×](\d{1,9})")


@dataclass(frozen=True)
class _Token:
    kind: str
    text: str
    column: int
    line: int | None
    """None in a program of one line."""


def _tokens(text: str) -> list[_Token]:
    out = []
    pos = 0
    several = "\n" in text.rstrip("\n")
    line, line_start = 1, 0

    def where(at: int) -> tuple[int, int | None]:
        return at - line_start + 1, line if several else None

    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            col, ln = where(pos)
            raise ProgramSyntaxError(f"unexpected character {text[pos]!r}", column=col,
                                     line=ln,
                                     expected="a name, an id (P3, B1), '(', 'xN' or ';'")
        kind = m.lastgroup or ""
        if kind not in ("space", "comment"):
            out.append(_Token(kind, m.group(), *where(pos)))
        if m.group() == "\n":
            line, line_start = line + 1, m.end()
        pos = m.end()
    out.append(_Token("end", "", *where(len(text))))
    return out


@dataclass(frozen=True)
class StepSpec:
    """One step as written, before it is looked up in a vocabulary."""

    name: str
    """The name, or the id as written (``P3``)."""
    is_id: bool
    """``name`` is an id (``P3``/``B1``), not a name."""
    at: tuple[float, ...] | None
    """Adverb coordinates in standard deviations, or None."""
    repeat: int
    column: int
    """1-based column where the step starts, within its line."""
    line: int | None = None
    """1-based line of the step in a program of several lines, else None."""

    @property
    def where(self) -> str:
        """``column 7`` or ``line 2, column 1``."""
        return _where(self.line, self.column)


@dataclass(frozen=True)
class Program:
    """A parsed skill program."""

    text: str
    steps: tuple[StepSpec, ...]


def _describe(tok: _Token) -> str:
    return "the end of the program" if tok.kind == "end" else repr(tok.text)


class _Parser:
    def __init__(self, text: str) -> None:
        self.toks = _tokens(text)
        self.i = 0

    @property
    def tok(self) -> _Token:
        return self.toks[self.i]

    def fail(self, expected: str) -> ProgramSyntaxError:
        return ProgramSyntaxError(f"expected {expected}, got {_describe(self.tok)}",
                                  column=self.tok.column, line=self.tok.line,
                                  expected=expected)

    def take(self, kind: str, text: str | None = None) -> _Token | None:
        t = self.tok
        if t.kind == kind and (text is None or t.text == text):
            self.i += 1
            return t
        return None

    def program(self) -> list[StepSpec]:
        steps: list[StepSpec] = []
        while True:
            while self.take("sep"):
                pass
            if self.tok.kind == "end":
                return steps
            steps.append(self.step())
            if self.tok.kind not in ("sep", "end"):
                raise self.fail("'(', 'xN' or ';' after a step")

    def step(self) -> StepSpec:
        start = self.tok
        if self.take("string"):
            name, is_id = start.text[1:-1].strip(), False
            if not name:
                raise ProgramSyntaxError("an empty name", column=start.column, line=start.line,
                                         expected="a name between the quotes")
        elif start.kind == "word" and not _REPEAT.fullmatch(start.text):
            words = []
            while self.tok.kind == "word" and not _REPEAT.fullmatch(self.tok.text):
                words.append(self.tok.text)
                self.i += 1
            name = " ".join(words)
            is_id = len(words) == 1 and _ID.fullmatch(name) is not None
        else:
            raise self.fail("a primitive or behaviour: a name, or an id such as P3 or B1")
        at = None
        repeat = 1
        if self.take("punct", "("):
            at = self.arguments()
        rep = self.tok
        if rep.kind == "word" and _REPEAT.fullmatch(rep.text):
            self.i += 1
            repeat = int(_REPEAT.fullmatch(rep.text).group(1))  # type: ignore[union-attr]
        elif self.take("punct", "*") or self.take("punct", "×"):
            num = self.tok
            if num.kind != "number" or not num.text.isdigit():
                raise self.fail("a whole number of repetitions after '*'")
            self.i += 1
            repeat = int(num.text)
        else:
            rep = None  # type: ignore[assignment]
        if rep is not None and not 1 <= repeat <= MAX_REPEAT:
            raise ProgramSyntaxError(f"{repeat} repetitions", column=rep.column, line=rep.line,
                                     expected=f"1 to {MAX_REPEAT} repetitions")
        if at is None and self.take("punct", "("):
            at = self.arguments()
        return StepSpec(name, is_id, at, repeat, start.column, start.line)

    def arguments(self) -> tuple[float, ...]:
        at: tuple[float, ...] | None = None
        while True:
            key = self.tok
            if self.take("punct", ")"):
                break
            if key.kind != "word" or key.text != "at":
                raise self.fail("'at=' (the adverb coordinates) or ')'")
            if at is not None:
                raise ProgramSyntaxError("'at' given twice", column=key.column, line=key.line,
                                         expected="one 'at=' per step")
            self.i += 1
            if not self.take("punct", "="):
                raise self.fail("'=' after 'at'")
            values = []
            while True:
                num = self.take("number")
                if num is None:
                    raise self.fail("a number (an adverb coordinate)")
                values.append(float(num.text))
                if self.tok.kind == "punct" and self.tok.text == "," and \
                        self.toks[self.i + 1].kind == "number":
                    self.i += 1
                    continue
                break
            at = tuple(values)
            if self.take("punct", ")"):
                break
            if not self.take("punct", ","):
                raise self.fail("',' or ')' after the coordinates")
        return at if at is not None else ()


def parse_program(text: str) -> Program:
    """Parse a skill program (the grammar is in this module's docstring).

    Raises:
        ProgramSyntaxError: naming the column and the expected token.
    """
    if not isinstance(text, str):
        raise ProgramSyntaxError(f"a program is text; got {type(text).__name__}", column=1,
                                 expected="text")
    steps = _Parser(text).program()
    if not steps:
        raise ProgramSyntaxError("an empty program", column=1,
                                 expected="a primitive or behaviour: a name, or an id such "
                                          "as P3 or B1")
    if len(steps) > MAX_STEPS:
        raise ProgramSyntaxError(f"{len(steps)} steps", column=steps[MAX_STEPS].column,
                                 line=steps[MAX_STEPS].line,
                                 expected=f"at most {MAX_STEPS} steps")
    return Program(text, tuple(steps))


# -- resolving names -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Step:
    """A step resolved in a vocabulary."""

    kind: str
    """``"primitive"`` or ``"behavior"``."""
    id: int
    name: str
    """The vocabulary's name of the primitive or behaviour."""
    at: tuple[float, ...] | None
    repeat: int
    column: int
    line: int | None = None

    @property
    def where(self) -> str:
        """``column 7`` or ``line 2, column 1``."""
        return _where(self.line, self.column)

    @property
    def label(self) -> str:
        """``P3 kick``: the id and the name, as the viewer shows them."""
        return f"{'P' if self.kind == 'primitive' else 'B'}{self.id} {self.name}"

    @property
    def text(self) -> str:
        """``P3 kick(at=0.8,0) x2``: the step as it is performed."""
        at = "" if self.at is None else "(at=" + ",".join(f"{u:g}" for u in self.at) + ")"
        return self.label + at + (f" x{self.repeat}" if self.repeat > 1 else "")


def _names(vocab: Vocabulary) -> str:
    items = [f"P{i} {n!r}" for i, n in enumerate(vocab.primitive_names)] + \
        [f"B{i} {n!r}" for i, n in enumerate(vocab.behavior_names)]
    return ", ".join(items)


def _lookup(spec: StepSpec, vocab: Vocabulary) -> tuple[str, int]:
    if spec.is_id:
        m = _ID.fullmatch(spec.name)
        assert m is not None  # the parser only marks ids that match
        kind = "primitive" if m.group(1) in "Pp" else "behavior"
        i, n = int(m.group(2)), vocab.n_primitives if kind == "primitive" else vocab.n_behaviors
        if i >= n:
            raise ProgramError(
                f"{spec.where}: no {'primitive' if kind == 'primitive' else 'behaviour'}"
                f" {spec.name}; the vocabulary has {'P' if kind == 'primitive' else 'B'}0 to "
                f"{'P' if kind == 'primitive' else 'B'}{n - 1}. Names and ids: {_names(vocab)}.")
        return kind, i
    for fold in (lambda s: s, str.casefold):
        hits = [("primitive", i) for i, n in enumerate(vocab.primitive_names)
                if fold(n) == fold(spec.name)] + \
               [("behavior", i) for i, n in enumerate(vocab.behavior_names)
                if fold(n) == fold(spec.name)]
        if len(hits) == 1:
            return hits[0]
        if len(hits) > 1:
            ids = " or ".join(f"{'P' if k == 'primitive' else 'B'}{i}" for k, i in hits)
            raise ProgramError(f"{spec.where}: {spec.name!r} names more than one "
                               f"skill; write {ids} instead.")
    raise ProgramError(f"{spec.where}: no primitive or behaviour named "
                       f"{spec.name!r}. Names and ids: {_names(vocab)}.")


def resolve_program(program: Program | str, vocab: Vocabulary) -> tuple[Step, ...]:
    """The program's steps with their primitive or behaviour ids.

    Raises:
        ProgramError: a name or id the vocabulary does not have (the message lists those it
            has), adverbs on a behaviour, or a behaviour without primitives.
    """
    prog = parse_program(program) if isinstance(program, str) else program
    out = []
    behaviors = vocab.behaviors
    for spec in prog.steps:
        kind, i = _lookup(spec, vocab)
        name = vocab.primitive_names[i] if kind == "primitive" else vocab.behavior_names[i]
        if kind == "behavior" and spec.at is not None:
            raise ProgramError(f"{spec.where}: 'at=' sets a primitive's adverbs; "
                               f"{spec.name!r} is behaviour B{i}.")
        if kind == "behavior" and not behaviors[i].primitives:
            raise ProgramError(f"{spec.where}: behaviour B{i} {name!r} has no "
                               "primitives to perform.")
        out.append(Step(kind, i, name, spec.at, spec.repeat, spec.column, spec.line))
    return tuple(out)


# -- performing ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Performance:
    """A performed program."""

    values: npt.NDArray[np.float64]
    """(F, d) float64 postures over the vocabulary's channels, radians, one frame apart."""
    primitives: npt.NDArray[np.int64]
    """(F,) int64 primitive driving each frame (during a transition: the one approached)."""
    steps: npt.NDArray[np.int64]
    """(F,) int64 program step of each frame (0-based; a transition belongs to the step it
    leads into)."""
    transition: npt.NDArray[np.bool_]
    """(F,) bool the frame is part of a transition between primitives."""
    switches: npt.NDArray[np.int64]
    """(K,) int64 first frame after each hand-over between primitives: the first frame of
    the transition, or of the next primitive when it needs none."""
    reached_end: bool
    """Every primitive reached its end region before its frame limit."""
    labels: tuple[str, ...]
    """Each step as performed: ``P3 name(at=0.5) x2``, ``B1 name``."""


@dataclass(frozen=True, eq=False)
class _Field:
    """What one primitive performance integrates (the primitive's own field, or one built
    around adverb coordinates)."""

    primitive: int
    flow: FlowField
    start_tree: cKDTree
    """Over the first postures of the field's sampled trajectories."""
    end_tree: cKDTree
    end_radius: float
    length: int
    speed: float
    """Median step of the mean of the field's sampled trajectories [rad/frame]: how fast
    the primitive moves (the samples' own steps are noisier, so faster)."""


def _speed(flow: FlowField) -> float:
    n = int(flow.lengths[0])
    if not np.all(flow.lengths == n):  # not from equal-length trajectories: the samples
        return flow.typical_step()
    mean = flow.postures.reshape(-1, n, flow.postures.shape[1]).mean(axis=0)  # (L, d)
    return float(np.median(np.linalg.norm(np.diff(mean, axis=0), axis=1))) or \
        flow.typical_step()


def _field(models: ForwardModels, primitive: int, at: tuple[float, ...] | None) -> _Field:
    m = models.models_[primitive]
    if at is None:
        flow = m.flow
        return _Field(primitive, flow, cKDTree(flow.postures[flow.starts]), m.end_tree,
                      m.end_radius, m.length, _speed(flow))
    traj = AdverbSpace.from_models(models, primitive).neighbourhood(at)  # (R, L, d)
    flow = FlowField.from_trajectories(traj, models.projection_,
                                       n_neighbors=models.n_neighbors)
    return _Field(primitive, flow, cKDTree(traj[:, 0]), cKDTree(traj[:, -1]), m.end_radius,
                  m.length, _speed(flow))


def _approach(f: _Field, x: npt.NDArray[np.float64], speed: float, top: float,
              max_frames: int) -> tuple[list[npt.NDArray[np.float64]], bool]:
    """Postures from ``x`` (not included) towards the field's starts, and whether they
    joined within ``max_frames``; ``speed`` is the current speed, ``top`` the fastest
    [rad/frame]."""
    k = min(f.flow.n_neighbors, f.start_tree.n)
    join = JOIN_STEPS * f.speed
    accel = APPROACH_ACCEL * top / APPROACH_SPEED
    out: list[npt.NDArray[np.float64]] = []
    while True:
        dist, idx = f.start_tree.query(x, k=k)
        dist, idx = np.atleast_1d(dist), np.atleast_1d(idx)
        w = 1.0 / (dist + 1e-9)
        target = (w / w.sum()) @ f.start_tree.data[idx]  # (d,) weighted nearest starts
        gap = target - x
        norm = float(np.linalg.norm(gap))
        if min(dist[0], norm) <= join:
            return out, True
        if len(out) >= max_frames:
            return out, False
        speed = min(top, speed + accel, norm)
        x = x + gap * (speed / max(norm, 1e-12))
        out.append(x)


def _run(f: _Field, x: npt.NDArray[np.float64], pull: float, max_frames: int,
         arrival: float | None = None) -> tuple[list[npt.NDArray[np.float64]], bool]:
    """Postures after ``x`` integrating the field from phase 0 to its end region (the loop
    of :meth:`ForwardModels.synthesize`), and whether it was reached. Entered at
    ``arrival`` [rad/frame] (None: the program's first posture, at rest in the field), the
    motion speeds up to the field's pace by :data:`APPROACH_ACCEL` of the primitive's
    pace a frame (:func:`~core.vocab.synthesis.run_primitive`'s ``ease``)."""
    ease = None if arrival is None else (arrival, APPROACH_ACCEL * f.speed)
    out, reached = run_primitive(f, x, 0.0, max_frames, pull, ease)
    return out[1:], reached


def perform(program: Program | str | Sequence[Step], models: ForwardModels,
            start: npt.ArrayLike | None = None, *, max_transition: int | None = None
            ) -> Performance:
    """Perform a skill program with the flow fields of ``models``.

    Args:
        program: the text, a parsed :class:`Program`, or resolved steps.
        models: fitted forward models of the vocabulary.
        start: (d,) first posture, radians (default: the first primitive's mean start, which
            needs no transition).
        max_transition: most frames a transition may take (default: three times the typical
            length of the primitive it leads into).

    Raises:
        ProgramError: the program does not parse or names what the vocabulary lacks.
        UnreachableStep: a step's start was not reached from the previous step's end.
    """
    check_is_fitted(models, "models_")
    vocab = models.vocabulary_
    steps = tuple(program) if not isinstance(program, (str, Program)) else \
        resolve_program(program, vocab)
    if max_transition is not None and not 1 <= int(max_transition) <= 1_000_000:
        raise ProgramError(f"max_transition must be 1 to 1000000 frames; got {max_transition}.")
    behaviors = vocab.behaviors
    d = len(vocab.channels)
    values: list[npt.NDArray[np.float64]] = []
    prims: list[int] = []
    step_of: list[int] = []
    moving: list[bool] = []
    switches: list[int] = []
    x: npt.NDArray[np.float64] | None = None
    if start is not None:
        x = np.asarray(start, dtype=np.float64).copy()
        if x.shape != (d,) or not np.all(np.isfinite(x)):
            raise DataError(f"a start posture has the vocabulary's {d} channels, finite; got "
                            f"shape {x.shape}.")
    done = True
    last_speed: float | None = None
    # No transition faster than the vocabulary's typical pace allows: between two fast
    # primitives in a program of slow ones, a transition at their pace stood out.
    pace = float(np.median([_speed(m.flow) for m in models.models_]))
    fields: dict[tuple[int, tuple[float, ...] | None], _Field] = {}
    for s, st in enumerate(steps):
        seq = [st.id] if st.kind == "primitive" else list(behaviors[st.id].primitives)
        for _ in range(st.repeat):
            for p in seq:
                at = st.at if st.kind == "primitive" else None
                if (p, at) not in fields:
                    try:
                        fields[p, at] = _field(models, p, at)
                    except ParameterError as e:  # adverbs the primitive does not have
                        raise ProgramError(f"step {s + 1} ({st.label}, {st.where}): "
                                           f"{e}") from None
                f = fields[p, at]
                if x is None:  # the program's first posture: the primitive's own start
                    x = f.start_tree.data.mean(axis=0) if st.at is not None else \
                        models.models_[p].start_posture.copy()
                    values.append(x)
                    prims.append(p)
                    step_of.append(s)
                    moving.append(False)
                else:
                    origin = "the start posture" if not values else \
                        f"where step {s} ended" if step_of[-1] != s else \
                        "where its previous primitive or repetition ended"
                    if not values:  # from a given start posture: it is the first frame
                        values.append(x)
                        prims.append(p)
                        step_of.append(s)
                        moving.append(True)
                    else:
                        switches.append(len(values))
                    top = APPROACH_SPEED * min(f.speed, last_speed or f.speed, pace)
                    speed = float(np.linalg.norm(values[-1] - values[-2])) \
                        if len(values) > 1 else 0.0
                    limit = max_transition or 3 * f.length
                    part, joined = _approach(f, x, min(speed, top), top, limit)
                    if not joined:
                        left = float(f.start_tree.query(part[-1] if part else x)[0])
                        raise UnreachableStep(
                            f"step {s + 1} ({st.label}, {st.where}): its start is "
                            f"unreachable from {origin}: after {limit} frames "
                            f"of transition the posture is still {left:.2f} rad from "
                            f"primitive P{p}'s starts (joined within "
                            f"{JOIN_STEPS * f.speed:.2f}). Put a step between them that "
                            "ends nearer, or allow a longer transition.", step=s)
                    values.extend(part)
                    prims.extend([p] * len(part))
                    step_of.extend([s] * len(part))
                    moving.extend([True] * len(part))
                    if part:
                        x = part[-1]
                # Entered at the speed the motion arrived with: a primitive whose
                # instances start fast (86_01's C) jumped from the transition's pace to its
                # own, 3.5 median steps at once.
                arrival = None if len(values) < 2 else \
                    float(np.linalg.norm(values[-1] - values[-2]))
                run, reached = _run(f, x, models.pull, 3 * f.length, arrival)
                done = done and reached
                values.extend(run)
                prims.extend([p] * len(run))
                step_of.extend([s] * len(run))
                moving.extend([False] * len(run))
                x = values[-1]
                last_speed = f.speed
    if not values:
        raise ProgramError("the program has no steps to perform.")
    return Performance(np.array(values), np.array(prims, dtype=np.int64),
                       np.array(step_of, dtype=np.int64), np.array(moving, dtype=bool),
                       np.array(switches, dtype=np.int64), bool(done),
                       tuple(st.text for st in steps))
