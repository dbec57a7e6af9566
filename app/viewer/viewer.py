"""The Viewer: one Viser server, a view per browser tab, edits through the shared service."""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any, ClassVar
from urllib.parse import quote

import numpy as np

from app.errors import P2V_ERRORS, AppError
from app.viewer import guard
from app.viewer.adverb_panel import fill_adverb_choices, populate_adverb_tab, run_adverbs
from app.viewer.capture_panel import draw_capture_frame, populate_capture_tab
from app.viewer.clusters_panel import (
    ClustersHandles,
    fill_primitives,
    populate_clusters_tab,
    session_of,
    update_sessions,
)
from app.viewer.curves_panel import draw_curves, draw_tracking, populate_curves_tab
from app.viewer.embedding_panel import draw_embedding, draw_transition_graph, legend
from app.viewer.humanoid_panel import (
    SKIN,
    SYNTH_COLOUR,
    HumanoidFigure,
    HumanoidGeometry,
    motion_qpos,
    populate_humanoid_tab,
    segment_qpos,
)
from app.viewer.markup import text
from app.viewer.playback_panel import bones, draw_figure, figure_frames
from app.viewer.program_panel import populate_program_tab, run_program, show_synthesis
from app.viewer.state import (
    COLOUR_BY,
    FIGURE_OFFSET,
    ClientState,
    HumanoidPlay,
    StickFigure,
    UnlockedWriteError,
    label_colours,
)
from app.viewer.synthesis_panel import (
    fill_synthesis_choices,
    populate_synthesis_tab,
)
from app.viewer.timeline_panel import (
    SPEEDS,
    populate_timeline_tab,
    segment_edit_at,
    update_timeline,
)

__all__ = ["Viewer", "ViewerError"]

FPS = 40.0
"""Playback ticks per second (poses sent to each tab)."""
CAPTURE_EVERY = 4
"""Captured volumes advance every this many ticks (voxel clouds are heavier than poses)."""
TIMELINE_EVERY = 5
"""The timeline's playhead is redrawn every this many ticks (8 times a second)."""
CAPTURE_RECORD = "capture_out/capture.npz"
"""Where a session's capture job keeps what the capture panel shows."""


class ViewerError(AppError):
    """The viewer cannot start safely."""


class Viewer:
    """Owns the ViserServer. Callbacks only queue work; a worker thread does it.

    Args:
        host: address to bind (127.0.0.1 unless told otherwise).
        port: port; 0 picks a free one.
        token: the API's token; when given, a browser must present it to the viewer too
            (see :mod:`app.viewer.guard`).
        public_urls: other base URLs the browser reaches the viewer at (Host check).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *, token: str | None = None,
                 public_urls: tuple[str | None, ...] = ()) -> None:
        import viser

        guard.install()  # before the server thread starts, so no request passes unchecked
        self.server = viser.ViserServer(host=host, port=port, label="p2v", verbose=False)
        self.port = self.server.get_port()
        check = guard.ViewerGuard(host, self.port, token, public_urls)
        guard.register(self.port, check)
        if not guard.verify(host, self.port, check):
            self.server.stop()
            raise ViewerError(f"viser {viser.__version__} serves requests without p2v's "
                              "viewer guard (token and origin checks); install the viser "
                              "version pyproject.toml names.")
        self.host = host
        self.token = token
        self.url = self.url_for("127.0.0.1" if host in ("0.0.0.0", "::", "") else host)
        self.store = None
        self.vocab = None
        self.synthesis = None
        self._lock = threading.Lock()
        self._clients: dict[int, ClientState] = {}
        self._preferred: str | None = None
        self._motions: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._qpos: dict[str, np.ndarray | None] = {}
        self._geometry: HumanoidGeometry | None = None
        self._records: dict[str, object] = {}
        self._tasks: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._run_tasks, name="p2v-viewer", daemon=True)
        self._player = threading.Thread(target=self._play_loop, name="p2v-player", daemon=True)
        self._worker.start()
        self._player.start()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

    # -- wiring ----------------------------------------------------------------------------
    def attach(self, store, vocab_service, synthesis=None) -> None:
        self.store = store
        self.vocab = vocab_service
        self.synthesis = synthesis
        vocab_service.subscribe(self._on_vocab_change)

    def prefer(self, session_id: str) -> None:
        """The next tab to connect opens this session."""
        with self._lock:
            self._preferred = session_id

    def url_for(self, hostname: str) -> str:
        """The viewer's address as reached at ``hostname``; with the token, so that a
        browser that opens it is let in (and then holds a cookie instead)."""
        name = f"[{hostname}]" if ":" in hostname else hostname
        query = f"/?token={quote(self.token, safe='')}" if self.token else ""
        return f"http://{name}:{self.port}{query}"

    def stop(self) -> None:
        guard.unregister(self.port)
        self._stop.set()
        self._tasks.put(None)
        self.server.stop()
        self._worker.join(timeout=5)
        self._player.join(timeout=5)

    @property
    def n_clients(self) -> int:
        with self._lock:
            return len(self._clients)

    def wait_idle(self, timeout: float = 10.0) -> None:
        """Block until queued work is done (tests)."""
        done = threading.Event()
        self._tasks.put(done.set)
        done.wait(timeout)

    # -- work queue ------------------------------------------------------------------------
    def _run_tasks(self) -> None:
        while not self._stop.is_set():
            task = self._tasks.get()
            if task is None:
                return
            try:
                task()
            except Exception as e:  # a failed redraw must not kill the viewer
                self._notify_all(f"viewer error: {text(e)}")

    def _submit(self, fn: Callable[[], None]) -> None:
        self._tasks.put(fn)

    def _notify_all(self, message: str) -> None:
        with self._lock:
            states = list(self._clients.values())
        for st in states:
            if st.clusters is not None:
                st.clusters.selection.content = message

    # -- clients ---------------------------------------------------------------------------
    def _derived_sessions(self) -> list[tuple[str, str]]:
        """Sessions there is something to show of: a vocabulary, or a capture alone (its
        derivation failed or has not run)."""
        if self.store is None:
            return []
        return [(s.id, s.name) for s in self.store.list()
                if self.store.vocabulary_path(s.id).is_file()
                or (self.store.folder(s.id) / CAPTURE_RECORD).is_file()]

    def _on_connect(self, client) -> None:
        sessions = self._derived_sessions()
        with self._lock:
            sid = self._preferred if self._preferred in dict(sessions) else \
                (sessions[-1][0] if sessions else None)
            state = ClientState(client=client, session=sid)
            self._clients[client.client_id] = state
        client.camera.position = (-0.3, -5.8, 2.4)
        client.camera.look_at = (-0.3, 0.0, 0.9)
        client.scene.add_grid("/grid", width=8.0, height=4.0, cell_size=0.5,
                              position=(0.0, 0.0, 0.0))
        populate_clusters_tab(state, sessions, self._act)
        populate_timeline_tab(state, self._act)
        populate_curves_tab(state, self._act)
        populate_synthesis_tab(state, self._act)
        populate_program_tab(state, self._act)
        populate_adverb_tab(state, self._act)
        populate_humanoid_tab(state, self._act)
        self._submit(lambda: self.redraw(state))
        self._submit(lambda: self._autoplay(state))

    def _on_disconnect(self, client) -> None:
        with self._lock:
            self._clients.pop(client.client_id, None)

    def _on_vocab_change(self, sid: str, vocab) -> None:
        with self._lock:
            states = list(self._clients.values())
        for st in states:
            with st.lock:
                mine = st.session == sid or st.session is None
                if st.session is None:
                    st.session = sid
            if mine:
                self._submit(lambda st=st: self.redraw(st))
            else:
                self._submit(lambda st=st: update_sessions(st, self._derived_sessions()))

    # -- drawing ---------------------------------------------------------------------------
    def _motion(self, sid: str) -> tuple[np.ndarray, np.ndarray]:
        hit = self._motions.get(sid)
        if hit is None:
            motion = self.vocab.motion(sid)
            hit = (motion.positions(), bones(motion)) if motion.skeleton is not None else \
                (np.zeros((motion.n_frames, 0, 3)), np.zeros((0, 2), dtype=np.int64))
            self._motions[sid] = hit
        return hit

    def _draw_curves(self, state: ClientState, vocab) -> None:
        try:
            motion = self.vocab.motion(state.session)
        except P2V_ERRORS:
            return
        draw_curves(state, vocab, motion)

    def geometry(self) -> HumanoidGeometry:
        """The humanoid's meshes, built on first use (a tenth of a second)."""
        if self._geometry is None:
            from core.sim import load_humanoid

            self._geometry = HumanoidGeometry(load_humanoid())
        return self._geometry

    def _session_qpos(self, sid: str) -> np.ndarray | None:
        """(T, nq) the session's motion on the humanoid, or None if it cannot be mapped."""
        if sid not in self._qpos:
            try:
                self._qpos[sid] = motion_qpos(self.geometry().model, self.vocab.motion(sid))
            except P2V_ERRORS:
                self._qpos[sid] = None
        return self._qpos[sid]

    def _record(self, sid: str):
        """The session's capture record (voxels, curves, model), or None."""
        if sid not in self._records:
            from core.capture.record import load_record

            path = self.store.folder(sid) / CAPTURE_RECORD
            try:
                self._records[sid] = load_record(path) if path.is_file() else None
            except P2V_ERRORS:
                self._records[sid] = None
        return self._records[sid]

    def _draw_capture(self, state: ClientState) -> None:
        record = self._record(state.session) if state.session else None
        if record is None:
            state.playback.update(capture=None)
            state.client.scene.remove_by_name("/capture")
            return
        handles = state.capture or populate_capture_tab(state, record, self._act)
        if state.framed != state.session:
            # Frame what there is: the capture alone, or it beside the embedding.
            state.update(framed=state.session)
            alone = not self.store.vocabulary_path(state.session).is_file()
            state.client.camera.position = (4.0, -5.0, 2.4) if alone else (1.2, -9.0, 3.3)
            state.client.camera.look_at = (4.0, 0.0, 0.9) if alone else (1.2, 0.0, 0.9)
        state.playback.update(capture=record, capture_frame=0)
        handles.frame.max = max(1, record.n_frames - 1)
        draw_capture_frame(state, record, 0)

    def redraw(self, state: ClientState) -> None:
        panel = self._clusters(state)
        update_sessions(state, self._derived_sessions())
        if state.session is None or self.vocab is None:
            panel.status.content = "No derived session yet: derive one on the page."
            return
        try:
            vocab = self.vocab.get(state.session)
        except P2V_ERRORS as e:
            panel.status.content = text(e)
            if self._record(state.session) is not None:
                panel.status.content = (
                    "No vocabulary yet (derive it on the sessions page); the capture is "
                    "shown: voxels grey, skeleton curve orange, model blue, Da Vinci "
                    "posture beside them.")
            self._draw_capture(state)
            return
        with state.lock:
            state.version += 1
            state.selected &= set(range(vocab.n_segments))
        draw_embedding(state, vocab,
                       lambda s, add: self._act("pick", state, {"segment": s, "add": add}),
                       flat=bool(panel.flat.value))
        panel.legend.content = legend(vocab, state.color_by)
        draw_transition_graph(state, vocab)
        fill_primitives(state, vocab, self._act)
        fill_synthesis_choices(state, vocab)
        fill_adverb_choices(state, vocab)
        self._describe_selection(state, vocab)
        update_timeline(state, vocab, self._global_frame(state, vocab), marks=True)
        self._draw_curves(state, vocab)
        self._draw_capture(state)

    @staticmethod
    def _clusters(state: ClientState) -> ClustersHandles:
        """The primitives panel (every tab has one from its first moment)."""
        assert state.clusters is not None, "populate_clusters_tab first"
        return state.clusters

    def _autoplay(self, state: ClientState) -> None:
        """A fresh tab plays the first segment of P0, so there is motion from the start."""
        if state.session is None or self.vocab is None or state.playback.playing is not None:
            return
        try:
            vocab = self.vocab.get(state.session)
        except P2V_ERRORS:
            return
        first = np.flatnonzero(vocab.primitive_labels == 0)
        if len(first):
            self._do("pick", state, {"segment": int(first[0])})

    def _describe_selection(self, state: ClientState, vocab) -> None:
        with state.lock:
            selected, playing = state.selected, state.playback.playing
        panel = self._clusters(state)
        if not selected:
            panel.selection.content = "Click a point to play its segment."
            return
        s = max(selected) if playing is None else playing
        a, b = vocab.bounds[s]
        p = int(vocab.primitive_labels[s])
        prim = f"P{p} {text(vocab.primitive_names[p])}" if p >= 0 else "unassigned"
        panel.selection.content = (
            f"Selected {len(selected)} segment(s). Playing segment {s}: frames {a}–{b} "
            f"({(b - a) / vocab.fps:.2f} s), {prim}, "
            f"B{int(vocab.behavior_labels[s])}")

    # -- actions (queued from callbacks) -----------------------------------------------------
    def _act(self, action: str, state: ClientState, args: dict[str, Any]) -> None:
        self._submit(lambda: self._do(action, state, args))

    def _edit(self, state: ClientState, op: str, **kw: Any) -> None:
        try:
            self.vocab.edit(state.session, op, **kw)  # listeners redraw every open view
        except P2V_ERRORS as e:
            self._clusters(state).selection.content = f"**Not done:** {text(e)}"

    def _do(self, action: str, state: ClientState, args: dict[str, Any]) -> None:
        """Run the handler of ``action`` (:attr:`_HANDLERS`); every action but choosing a
        session needs one chosen."""
        handler = self._HANDLERS.get(action)
        if handler is None:
            raise ViewerError(f"unknown viewer action {action!r}; known: "
                              f"{sorted(self._HANDLERS)}.")
        if action != "select_session" and state.session is None:
            return
        handler(self, state, args)

    def _on_select_session(self, state: ClientState, args: dict[str, Any]) -> None:
        sid = session_of(args["value"])
        if sid and sid != state.session:
            with state.lock:
                state.session, state.selected, state.checked = sid, frozenset(), frozenset()
                state.playback.playing = None
            self.redraw(state)

    def _on_redraw(self, state: ClientState, args: dict[str, Any]) -> None:
        self.redraw(state)

    def _on_color(self, state: ClientState, args: dict[str, Any]) -> None:
        value = str(args["value"])
        state.update(color_by=value if value in COLOUR_BY else "behaviour")
        self.redraw(state)

    def _on_pick(self, state: ClientState, args: dict[str, Any]) -> None:
        s = int(args["segment"])
        with state.lock:
            if args.get("add") or state.selected == {s}:
                state.selected ^= {s}  # with a modifier: add or remove; again: clear
            else:
                state.selected = frozenset({s})
            pb = state.playback
            pb.playing = s if s in state.selected else None
            pb.frame, pb.clock = 0, 0.0
        self._start_playback(state)
        self.redraw(state)

    def _on_seek_global(self, state: ClientState, args: dict[str, Any]) -> None:
        self._goto(state, int(args["frame"]))

    def _on_transport(self, state: ClientState, args: dict[str, Any]) -> None:
        self._transport(state, args["key"])

    def _on_speed(self, state: ClientState, args: dict[str, Any]) -> None:
        state.playback.update(speed=float(str(args["value"]).rstrip("x"))
                              if args["value"] in SPEEDS else 1.0)

    def _on_loop(self, state: ClientState, args: dict[str, Any]) -> None:
        state.playback.update(loop=bool(args["value"]))

    def _on_segment_edit(self, state: ClientState, args: dict[str, Any]) -> None:
        vocab = self.vocab.get(state.session)
        frame = self._global_frame(state, vocab)
        kw = segment_edit_at(vocab, args["op"], frame)
        assert state.timeline is not None, "populate_timeline_tab first"
        state.timeline.info.content = "deriving the vocabulary again…"
        try:
            self.vocab.resegment(state.session, args["op"], **kw)  # listeners redraw
        except P2V_ERRORS as e:
            state.timeline.info.content = f"**Not done:** {text(e)}"
            return
        # Play on from the same frame, in the new segmentation.
        state.playback.update(playing=None)
        self._goto(state, frame)

    def _on_curves(self, state: ClientState, args: dict[str, Any]) -> None:
        self._draw_curves(state, self.vocab.get(state.session))

    def _on_clear(self, state: ClientState, args: dict[str, Any]) -> None:
        with state.lock:
            state.selected = frozenset()
            state.playback.playing = None
        self.redraw(state)

    def _on_tick(self, state: ClientState, args: dict[str, Any]) -> None:
        p = args["primitive"]
        with state.lock:
            state.checked = state.checked | {p} if args["value"] else state.checked - {p}

    def _on_merge(self, state: ClientState, args: dict[str, Any]) -> None:
        self._edit(state, "merge", primitives=sorted(state.checked))
        state.update(checked=frozenset())

    def _on_rename(self, state: ClientState, args: dict[str, Any]) -> None:
        checked = state.checked
        if len(checked) != 1:
            self._clusters(state).selection.content = \
                "**Tick exactly one primitive to rename.**"
            return
        self._edit(state, "rename", primitive=next(iter(checked)), name=args["name"])

    def _on_split_selected(self, state: ClientState, args: dict[str, Any]) -> None:
        vocab = self.vocab.get(state.session)
        segs = sorted(state.selected)
        prims = {int(vocab.primitive_labels[s]) for s in segs}
        if len(prims) != 1:
            self._clusters(state).selection.content = (
                "**Select points of one primitive to split them off.**")
            return
        self._edit(state, "split", primitive=prims.pop(), segments=segs)
        state.update(selected=frozenset())

    def _on_split_auto(self, state: ClientState, args: dict[str, Any]) -> None:
        checked = state.checked
        if len(checked) != 1:
            self._clusters(state).selection.content = \
                "**Tick exactly one primitive to split.**"
            return
        self._edit(state, "split", primitive=next(iter(checked)))
        state.update(checked=frozenset())

    def _on_undo(self, state: ClientState, args: dict[str, Any]) -> None:
        self._edit(state, "undo")

    def _on_redo(self, state: ClientState, args: dict[str, Any]) -> None:
        self._edit(state, "redo")

    def _on_synthesize(self, state: ClientState, args: dict[str, Any]) -> None:
        self._synthesize(state, args["choice"])

    def _on_clear_synthesis(self, state: ClientState, args: dict[str, Any]) -> None:
        state.playback.update(synth_figure=None)
        self._hide_humanoid(state, "synth")
        state.client.scene.remove_by_name("/synth")
        if state.synthesis is not None:
            state.synthesis.info.content = ""

    def _on_capture_seek(self, state: ClientState, args: dict[str, Any]) -> None:
        with state.lock:
            record = state.playback.capture
            if record is None:
                return
            t = state.playback.capture_frame = min(int(args["frame"]), record.n_frames - 1)
        draw_capture_frame(state, record, t)

    def _on_preview_mode(self, state: ClientState, args: dict[str, Any]) -> None:
        self._start_playback(state)

    _HANDLERS: ClassVar[dict[str, Callable[[Viewer, ClientState, dict[str, Any]], None]]] = {
        "select_session": _on_select_session, "redraw": _on_redraw, "color": _on_color,
        "pick": _on_pick, "seek_global": _on_seek_global, "transport": _on_transport,
        "speed": _on_speed, "loop": _on_loop, "segment_edit": _on_segment_edit,
        "curves": _on_curves, "clear": _on_clear, "tick": _on_tick, "merge": _on_merge,
        "rename": _on_rename, "split_selected": _on_split_selected,
        "split_auto": _on_split_auto, "undo": _on_undo, "redo": _on_redo,
        "synthesize": _on_synthesize, "clear_synthesis": _on_clear_synthesis,
        "capture_seek": _on_capture_seek, "preview_mode": _on_preview_mode,
        # The skill panels (app.viewer.program_panel, adverb_panel).
        "perform": run_program, "adverbs": run_adverbs,
    }
    """Action name -> handler; panels queue actions by name (:meth:`_act`), a new panel adds
    its own here."""

    def _synthesize(self, state: ClientState, choice: str) -> None:
        if self.synthesis is None or not choice or choice[0] not in "PB":
            return
        assert state.synthesis is not None, "populate_synthesis_tab first"
        info = state.synthesis.info
        kind, ident = choice[0], int(choice[1:].split(maxsplit=1)[0])
        vocab = self.vocab.get(state.session)
        selected = state.selected
        start = int(vocab.bounds[max(selected)][0]) if selected else None
        try:
            _, synth = self.synthesis.synthesize(
                state.session, primitive=ident if kind == "P" else None,
                behavior=ident if kind == "B" else None, start_frame=start)
        except P2V_ERRORS as e:
            info.content = f"**Not done:** {text(e)}"
            return
        if self._humanoid_on(state):
            info.content = "retargeting to the humanoid…"
        where = show_synthesis(self, state, synth.values, vocab, f"synthesis: {choice}")
        if where.startswith("not shown"):
            info.content = "This vocabulary has no skeleton to show."
            return
        info.content = (
            f"Synthesised {text(choice)}{' on the humanoid' if where == 'on the humanoid' else ''}"
            f": {len(synth.values)} frames, end region "
            f"{'reached' if synth.reached_end else 'not reached'}"
            + (f", from segment {max(selected)}" if selected else ""))

    # -- playback --------------------------------------------------------------------------
    def _humanoid_on(self, state: ClientState) -> bool:
        return state.humanoid is not None and bool(state.humanoid.on.value)

    def _preview(self, state: ClientState, qpos: np.ndarray, fps: float) -> np.ndarray:
        """The frames to show: the reference itself, or the humanoid tracking it under
        physics (run here, on the worker thread, before playback starts)."""
        panel = state.humanoid
        assert panel is not None, "populate_humanoid_tab first"
        if panel.preview.value != "physics":
            panel.tracking.content = ""
            state.playback.update(track_error=None)
            draw_tracking(state, None, fps)
            return qpos
        from core.sim import track

        support = bool(panel.support.value)
        res = track(self.geometry().model, qpos, fps, support=support)
        err = np.sqrt(np.mean((res.qpos[:, 7:] - qpos[:, 7:]) ** 2, axis=1))  # (F,) rad
        draw_tracking(state, err, fps)
        fall = "" if support else (
            f", fell after {res.fall_time:.2f} s" if res.fall_time is not None
            else ", stayed up")
        summary = (f"Physics ({'root supported' if support else 'no support'}): joint RMS "
                   f"{res.rms_total:.3f} rad{fall}")
        state.playback.update(track_error=err, tracking_summary=summary)
        panel.tracking.content = summary
        return np.asarray(res.qpos)

    def _show_humanoid(self, state: ClientState, key: str, qpos: np.ndarray,
                       offset: np.ndarray, fps: float, first: int = 0,
                       label: str = "") -> None:
        """Play ``qpos`` on the humanoid ``key`` ("humanoid": the exemplar, "synth": the
        synthesis), making its figure if it has none."""
        current: HumanoidPlay | None = getattr(state.playback, key)
        fig = current.figure if current is not None else HumanoidFigure(
            state.client.scene, self.geometry(), f"/{key}", offset,
            colour=SYNTH_COLOUR if key == "synth" else SKIN)
        if label:
            fig.label(label)
        play = HumanoidPlay(figure=fig, qpos=qpos, step=max(1, int(round(fps / FPS))),
                            fps=fps)  # step: real time at FPS ticks
        state.playback.update(**{key: play})
        fig.show(qpos[first])

    def _hide_humanoid(self, state: ClientState, key: str) -> None:
        with state.lock:  # first: the player stops using the figure
            current: HumanoidPlay | None = getattr(state.playback, key)
            setattr(state.playback, key, None)
        if current is not None:
            current.figure.remove()

    def _start_playback(self, state: ClientState) -> None:
        with state.lock:
            playing, frame = state.playback.playing, state.playback.frame
        if playing is None:
            state.client.scene.remove_by_name("/figure")
            self._hide_humanoid(state, "humanoid")
            return
        vocab = self.vocab.get(state.session)
        a, b = (int(x) for x in vocab.bounds[playing])
        on = self._humanoid_on(state)
        if on and state.session not in self._qpos and state.humanoid is not None:
            state.humanoid.fps_info.content = "retargeting the motion to the humanoid…"
        qpos = self._session_qpos(state.session) if on else None
        update_timeline(state, vocab, a + frame)
        if qpos is not None:
            state.client.scene.remove_by_name("/figure")
            state.playback.update(figure=None)
            q = self._preview(state, segment_qpos(qpos, a, b), vocab.fps)
            p = int(vocab.primitive_labels[playing])
            self._show_humanoid(state, "humanoid", q, FIGURE_OFFSET, vocab.fps,
                                first=min(frame, len(q) - 1),
                                label=f"exemplar: segment {playing}, " + (
                                    f"P{p} {vocab.primitive_names[p]}" if p >= 0
                                    else "unassigned"))
            return
        self._hide_humanoid(state, "humanoid")
        positions, bone_index = self._motion(state.session)
        if not len(bone_index):
            return
        frames = figure_frames(positions, a, b)
        colour = label_colours([vocab.primitive_labels[playing]], vocab.n_primitives)[0]
        figure = StickFigure(frames=frames, bones=bone_index,
                             colour=(int(colour[0]), int(colour[1]), int(colour[2])),
                             fps=vocab.fps)
        state.playback.update(figure=figure)
        draw_figure(state, frames[min(frame, len(frames) - 1)], bone_index, figure.colour)

    # -- the timeline ------------------------------------------------------------------------
    def _global_frame(self, state: ClientState, vocab) -> int:
        """The playhead as a frame of the whole motion."""
        with state.lock:
            pb = state.playback
            playing, frame, at = pb.playing, pb.frame, pb.at
        if playing is None or playing >= vocab.n_segments:
            return int(at)
        return int(vocab.bounds[playing][0]) + frame

    def _goto(self, state: ClientState, frame: int, play: bool | None = None) -> None:
        """Put the playhead at ``frame`` of the motion: the segment holding it plays from
        there (a seek inside the segment being played only moves the playhead)."""
        vocab = self.vocab.get(state.session)
        frame = int(np.clip(frame, 0, vocab.n_frames - 1))
        starts = np.asarray(vocab.bounds, dtype=np.int64)[:, 0]
        s = int(np.clip(np.searchsorted(starts, frame, side="right") - 1, 0,
                        vocab.n_segments - 1))
        a, b = (int(x) for x in vocab.bounds[s])
        frame = int(np.clip(frame, a, b - 1))
        pb = state.playback
        pb.update(at=frame)
        if play is not None:
            self._clusters(state).play.value = play
        with state.lock:
            same = s == pb.playing
            if not same:
                state.selected, pb.playing = frozenset({s}), s
            pb.frame, pb.clock = frame - a, float(frame - a)
        if same:
            update_timeline(state, vocab, frame)
            return
        self._start_playback(state)
        self.redraw(state)

    def _transport(self, state: ClientState, key: str) -> None:
        vocab = self.vocab.get(state.session)
        now = self._global_frame(state, vocab)
        starts = np.asarray(vocab.bounds, dtype=np.int64)[:, 0]
        playing = state.playback.playing
        s = playing if playing is not None else \
            int(np.clip(np.searchsorted(starts, now, side="right") - 1, 0, len(starts) - 1))
        if key == "play/pause":
            play = self._clusters(state).play
            play.value = not play.value
            if playing is None:
                self._goto(state, now)
        elif key in ("◀", "▶"):
            self._goto(state, now + (1 if key == "▶" else -1), play=False)
        elif key == "|◀":
            # To the segment's start, or the previous one's when already there.
            back = s if now > starts[s] else max(s - 1, 0)
            self._goto(state, int(starts[back]))
        elif key == "▶|":
            self._goto(state, int(starts[min(s + 1, len(starts) - 1)]))
        elif key == "next_play":  # the player reached a segment's end, not looping
            state.playback.update(advancing=False)
            self._goto(state, int(starts[(s + 1) % len(starts)]))

    def _advance(self, st: ClientState, n: int, fps: float) -> int:
        """The next frame to show of a segment of ``n`` frames at ``fps``, moving the clock
        by the playback speed in real time; at the end, loop or ask for the next segment."""
        playing = bool(self._clusters(st).play.value)
        ask_next = False
        pb = st.playback
        with st.lock:  # the callbacks' threads write the clock too (seek, pick)
            if playing and not pb.advancing:
                pb.clock += pb.speed * fps / FPS
            k = int(pb.clock)
            if k >= n:
                if pb.loop:
                    pb.clock %= n
                    k = int(pb.clock)
                else:
                    pb.clock, k = float(n - 1), n - 1
                    if not pb.advancing:
                        pb.advancing = ask_next = True
            pb.frame = k
        if ask_next:
            self._act("transport", st, {"key": "next_play"})
        return k

    def _tick_timeline(self, st: ClientState) -> None:
        if st.session is None or st.playback.playing is None \
                or not self._clusters(st).play.value:
            return
        vocab = self.vocab.get(st.session)
        frame = self._global_frame(st, vocab)
        with st.lock:
            if frame == st.playback.drawn:
                return
            st.playback.drawn = frame
        update_timeline(st, vocab, frame)

    def _tick_humanoids(self, st: ClientState) -> None:
        pb = st.playback
        with st.lock:
            synth = pb.synth
            if synth is not None:
                k = pb.synth_frame = (pb.synth_frame + synth.step) % len(synth.qpos)
        if synth is not None:
            synth.figure.show(synth.qpos[k])
        with st.lock:
            humanoid, err, summary = pb.humanoid, pb.track_error, pb.tracking_summary
            if humanoid is None or pb.playing is None:
                return
        k = self._advance(st, len(humanoid.qpos), humanoid.fps)
        humanoid.figure.show(humanoid.qpos[k])
        panel = st.humanoid
        if err is not None and panel is not None:
            panel.tracking.content = f"{summary}  \nnow {err[k]:.3f} rad"
        # Frames drawn per second, shown once a second.
        now = time.perf_counter()
        shown = None
        with st.lock:
            t0, n = pb.fps_clock or (now, 0)
            if now - t0 >= 1.0:
                shown = pb.shown_fps = n / (now - t0)
                pb.fps_clock = (now, 0)
            else:
                pb.fps_clock = (t0, n + 1)
        if shown is not None and panel is not None:
            panel.fps_info.content = f"{shown:.0f} frames/s"

    def _tick_capture(self, st: ClientState, tick: int) -> None:
        panel = st.capture
        if tick % CAPTURE_EVERY or panel is None or not panel.play.value:
            return
        pb = st.playback
        with st.lock:
            record = pb.capture
            if record is None:
                return
            t = pb.capture_frame = (pb.capture_frame + 1) % record.n_frames
        draw_capture_frame(st, record, t)
        panel.frame.value = t  # the slider in step with the frame shown

    def _tick_figures(self, st: ClientState) -> None:
        """The stick figures: the synthesis's, and the segment's when not on the humanoid."""
        pb = st.playback
        with st.lock:
            synth = pb.synth_figure
            if synth is not None:
                k = pb.synth_frame = (pb.synth_frame + 1) % len(synth.frames)
        if synth is not None:
            try:
                draw_figure(st, synth.frames[k], synth.bones, synth.colour,
                            name="/synth/bones")
            except Exception:  # the tab went away mid-frame
                pass
        with st.lock:
            figure = pb.figure
            if pb.playing is None or figure is None:
                return
        k = self._advance(st, len(figure.frames), figure.fps)
        draw_figure(st, figure.frames[k], figure.bones, figure.colour)

    def _tick(self, st: ClientState, tick: int) -> None:
        """One tick of one tab; a step that fails (the tab went away mid-frame) does not
        stop the others."""
        steps: list[Callable[[], None]] = [lambda: self._tick_capture(st, tick),
                                           lambda: self._tick_humanoids(st)]
        if tick % TIMELINE_EVERY == 0:
            steps.append(lambda: self._tick_timeline(st))
        steps.append(lambda: self._tick_figures(st))
        for step in steps:
            try:
                step()
            except UnlockedWriteError:
                raise  # a bug in the viewer, not a tab gone: said (by the loop), not swallowed
            except Exception:  # the tab went away mid-frame
                pass

    def _play_loop(self) -> None:
        period = 1.0 / FPS
        tick = 0
        while not self._stop.is_set():
            t0 = time.perf_counter()
            tick += 1
            with self._lock:
                states = list(self._clients.values())
            for st in states:
                try:
                    self._tick(st, tick)
                except UnlockedWriteError as e:
                    self._notify_all(f"viewer error: {text(e)}")
            self._stop.wait(max(0.0, period - (time.perf_counter() - t0)))
