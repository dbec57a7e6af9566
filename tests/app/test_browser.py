"""End to end in headless Chromium: upload, derive, viewer drawn, merge in the viewer."""

from __future__ import annotations

import io
import os
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.app.browser import (  # skips this module without Chromium
    ARGS,
    CHROMIUM,
    DEMO,
    ROOT,
    get_json,
    playwright,
    start_server,
)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    proc, base, _ = start_server(tmp_path_factory.mktemp("browser") / "sessions")
    yield base
    proc.terminate()
    proc.wait(timeout=20)


def test_the_viewer_needs_the_token_and_refuses_other_sites(tmp_path):
    """With --token, a browser that was given the token sees the viewer; a second one
    gets a 401, and a page of another site cannot open the viewer's WebSocket."""
    proc, base, vport = start_server(tmp_path / "sessions", "--token", "T0k")
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{vport}/?token=T0k")
            page.get_by_text("No derived session yet").first.wait_for(timeout=60_000)
            assert "token" not in page.url  # traded for a cookie
            stranger = browser.new_context().new_page()
            assert stranger.goto(f"http://127.0.0.1:{vport}/").status == 401
            # A page served elsewhere (the API's origin here) tries the viewer's socket
            # with the cookie the first tab holds: the origin check refuses it.
            page.goto(f"{base}/?token=T0k")
            closed = page.evaluate("""port => new Promise(done => {
                const ws = new WebSocket(`ws://127.0.0.1:${port}`, ["viser-v" + "0"]);
                ws.onopen = () => done("open"); ws.onerror = () => done("refused");
            })""", vport)
            assert closed == "refused"
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def image_spread(png: bytes) -> tuple[float, int]:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64)
    colours = len(np.unique((img // 16).reshape(-1, 3), axis=0))
    return float(img.std()), colours


def test_upload_derive_view_and_merge(server, tmp_path):
    shots = os.environ.get("P2V_SCREENSHOTS")  # a folder to keep the pictures in
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1200, "height": 640})
        page.goto(server + "/")
        page.set_input_files("#files", [str(DEMO / "86_01.amc"), str(DEMO / "86.asf")])
        page.fill("#name", "CMU 86_01")
        page.click("#upload-button")
        page.wait_for_selector("tr[data-session]", timeout=30_000)
        page.click("button[data-action=derive]")
        page.wait_for_selector("[data-state=derived]", timeout=120_000)
        if shots:
            page.screenshot(path=str(Path(shots) / "sessions-page.png"))
        sid = page.get_attribute("tr[data-session]", "data-session")
        before = len(get_json(f"{server}/api/sessions/{sid}/vocabulary")["primitives"])
        assert before >= 2

        with page.expect_popup() as popup:
            page.click("a[data-action=viewer]")
        viewer = popup.value
        viewer.set_viewport_size({"width": 1400, "height": 850})
        viewer.get_by_text(re.compile(r"^P0 ")).first.wait_for(timeout=60_000)
        viewer.wait_for_timeout(3000)  # let the scene draw
        canvas = viewer.locator("canvas").first
        spread, colours = image_spread(canvas.screenshot())
        assert spread > 5 and colours > 8, "the 3D view looks blank"
        if shots:
            viewer.screenshot(path=str(Path(shots) / "viewer.png"))

        labels = viewer.locator("label", has_text=re.compile(r"^P[01] "))
        for i in range(2):
            viewer.get_by_label(labels.nth(i).inner_text()).check()
        viewer.get_by_role("button", name="Merge ticked primitives").click()
        deadline = time.monotonic() + 30
        after = before
        while time.monotonic() < deadline and after == before:
            time.sleep(0.3)
            after = len(get_json(f"{server}/api/sessions/{sid}/vocabulary")["primitives"])
        assert after == before - 1
        # The viewer redraws from the same stored vocabulary (the humanoid streaming poses
        # at the same time, on a software renderer: allow it a while).
        viewer.get_by_text(re.compile(rf"\*?{after}\*? primitives|{after} primitives")).first \
            .wait_for(timeout=60_000)
        browser.close()


@pytest.fixture(scope="module")
def derived(server):
    """A session of CMU 86_01 derived through the API."""
    files = {n: (DEMO / n).read_bytes() for n in ("86_01.amc", "86.asf")}
    import httpx

    with httpx.Client(base_url=server, timeout=30) as c:
        sid = c.post("/api/sessions", files=[("files", (n, b)) for n, b in files.items()]
                     ).json()["id"]
        c.post(f"/api/sessions/{sid}/derive")
        deadline = time.monotonic() + 120
        while c.get(f"/api/sessions/{sid}").json()["state"] != "derived":
            assert time.monotonic() < deadline, "derive did not finish"
            time.sleep(0.3)
    return sid


def viewer_of(server: str, sid: str) -> str:
    import httpx

    return httpx.get(f"{server}/api/sessions/{sid}/viewer", follow_redirects=False
                     ).headers["location"]


def test_humanoid_plays_in_the_viewer(server, derived):
    """A fresh viewer tab plays P0's first segment on the MuJoCo humanoid: the poses
    stream at >= 30 frames per second and the picture changes; the synthesis panel then
    synthesises P0 and says how long it runs."""
    viewer_url = viewer_of(server, derived)
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1000, "height": 700})
        page.goto(viewer_url)
        rate = page.get_by_text(re.compile(r"^\d+ frames/s$")).first
        rate.wait_for(timeout=60_000)
        page.wait_for_timeout(2500)  # a few more one-second windows
        fps = int(rate.inner_text().split()[0])
        sys.stdout.write(f"\nhumanoid playback in the browser: {fps} frames/s\n")  # -s shows it
        assert fps >= 30, f"the humanoid plays at {fps} frames/s"
        canvas = page.locator("canvas").first
        first = canvas.screenshot()
        page.wait_for_timeout(700)
        assert canvas.screenshot() != first, "the humanoid does not move"

        # Synthesis panel: the first skill, synthesised and played beside the exemplar.
        page.get_by_role("button", name="Synthesize (from the selected segment)").click()
        done = page.get_by_text(re.compile(r"^Synthesised P0 .*: \d+ frames, end region"))
        done.first.wait_for(timeout=60_000)
        frames = int(re.search(r": (\d+) frames", done.first.inner_text()).group(1))
        assert frames > 10, done.first.inner_text()

        # A second synthesis in the same tab (it used to fail on the first one's figure).
        page.get_by_label("Skill").click()
        page.get_by_role("option", name=re.compile(r"^P1 ")).click()
        page.get_by_role("button", name="Synthesize (from the selected segment)").click()
        again = page.get_by_text(re.compile(r"^Synthesised P1 .*: \d+ frames, end region"))
        again.first.wait_for(timeout=60_000)
        assert page.get_by_text(re.compile("viewer error")).count() == 0
        browser.close()


PAYLOADS = [
    "<iframe srcdoc=\"<script>parent.document.title='pwned'</script>\"></iframe>",
    "<object data=\"data:text/html,<script>parent.document.title='pwned'</script>\">"
    "</object>",
    "<img src=\"http://beacon.invalid/i.png\" onerror=\"document.title='pwned'\">",
    "<style>body{display:none}</style>![b](http://beacon.invalid/m.png)",
]


def test_names_with_markup_show_as_text_in_the_viewer(server, derived):
    """Primitive and behaviour names that are HTML or markdown are shown as typed: no
    frame, object, image or style appears, no script runs, nothing is fetched."""
    import httpx

    base = f"{server}/api/sessions/{derived}/vocabulary"
    vocab = httpx.get(base).json()
    for i, p in enumerate(vocab["primitives"]):
        assert httpx.post(f"{base}/rename", json={"primitive": p["id"],
                          "name": PAYLOADS[i % len(PAYLOADS)]}).status_code == 200
    for i, b in enumerate(vocab["behaviors"]):
        assert httpx.post(f"{base}/rename", json={"behavior": b["id"],
                          "name": PAYLOADS[(i + 1) % len(PAYLOADS)]}).status_code == 200
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1200, "height": 800})
        fetched: list[str] = []
        page.on("request", lambda r: fetched.append(r.url))
        page.goto(viewer_of(server, derived))
        title = page.title()
        # The behaviours' names are in the status text, the primitives' in the checkboxes
        # and in the text of the segment being played.
        page.get_by_text(re.compile(r"B0 <")).first.wait_for(timeout=60_000)
        page.get_by_text(re.compile(r"P0 <iframe")).first.wait_for(timeout=30_000)
        page.wait_for_timeout(1500)
        assert page.locator("iframe, object, embed, style:has-text('display:none')"
                            ).count() == 0
        assert page.locator("img[src*='beacon']").count() == 0
        assert page.title() == title != "pwned"
        assert not [u for u in fetched if "beacon" in u]
        assert page.locator("body").is_visible()
        browser.close()


def test_a_page_of_another_site_cannot_change_anything(server, derived):
    """Without a token: a page elsewhere (here a data: URL, origin "null", and the viewer's
    own origin on another port) sends the requests a cross-site attacker would; none lands."""
    import httpx

    # An edit to undo, so that an undo that lands shows.
    assert httpx.post(f"{server}/api/sessions/{derived}/vocabulary/rename",
                      json={"primitive": 0, "name": "kept"}).status_code == 200
    before = httpx.get(f"{server}/api/sessions/{derived}/vocabulary").json()["history"]
    sessions = len(httpx.get(f"{server}/api/sessions").json())
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page()
        for origin in ("data:text/html,<title>elsewhere</title>", viewer_of(server, derived)):
            page.goto(origin)
            statuses = page.evaluate(r"""async ([api, sid]) => {
                const out = [];
                const form = new FormData();
                // A motion the server would accept: 300 frames of two channels.
                const rows = Array.from({length: 300}, (_, i) => `${i / 100},${i / 50}`);
                form.append("files", new Blob(["a.rx,a.ry\n" + rows.join("\n")]),
                            "planted.csv");
                for (const [url, body] of [[`${api}/api/sessions/${sid}/vocabulary/undo`, null],
                                           [`${api}/api/sessions`, form]]) {
                    try {
                        const r = await fetch(url, {method: "POST", body, mode: "cors"});
                        out.push(r.status);
                    } catch (e) { out.push("blocked"); }
                    await fetch(url, {method: "POST", body, mode: "no-cors"}).catch(() => 0);
                }
                return out;
            }""", [server, derived])
            assert all(s in (403, "blocked") for s in statuses), (origin, statuses)
        browser.close()
    assert httpx.get(f"{server}/api/sessions/{derived}/vocabulary").json()["history"] == before
    assert len(httpx.get(f"{server}/api/sessions").json()) == sessions


def test_the_timeline_shows_the_labels_frame_for_frame(server, derived, tmp_path):
    """The timeline's bars, read back from the page, give every frame the colour of its
    primitive and behaviour in the labels table; the space bar pauses, PageDown seeks."""
    import base64

    import httpx
    from PIL import Image

    from app.viewer.state import UNASSIGNED_COLOUR, label_colours
    from app.viewer.timeline_panel import GAP, ROW, STRIPE, WIDTH, frame_colours
    from core.vocab.vocabulary import load_vocabulary

    npz = tmp_path / "v.npz"
    npz.write_bytes(httpx.get(f"{server}/api/sessions/{derived}/vocabulary/download/arrays"
                              ).content)
    vocab = load_vocabulary(npz)
    csv = httpx.get(f"{server}/api/sessions/{derived}/vocabulary/download/labels").text
    table = np.array([[int(x) for x in line.split(",")] for line in csv.split()[1:]])
    assert table.shape == (vocab.n_frames, 4)
    # The colours the embedding gives each frame's primitive and behaviour, by the CSV.
    prim = label_colours(table[:, 2], vocab.n_primitives)
    beh = label_colours(table[:, 3], vocab.n_behaviors)
    np.testing.assert_array_equal(np.stack(frame_colours(vocab)), np.stack([prim, beh]))
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(viewer_of(server, derived))
        where = page.get_by_text(re.compile(r"^frame \d+ of \d+"))
        where.first.wait_for(timeout=60_000)
        page.keyboard.press("Space")  # pause, so the playhead stays put
        page.wait_for_timeout(800)
        page.keyboard.press("PageDown")  # the next segment's first frame
        second = int(vocab.bounds[1][0])
        page.get_by_text(re.compile(rf"^frame {second} of")).first.wait_for(timeout=10_000)
        page.wait_for_timeout(500)
        src = page.evaluate("""async ([w, h]) => {
            const img = [...document.querySelectorAll("img")].find(
                i => i.naturalWidth === w && i.naturalHeight === h);
            const blob = await (await fetch(img.src)).blob();
            const buf = new Uint8Array(await blob.arrayBuffer());
            let s = ""; for (const b of buf) s += String.fromCharCode(b);
            return btoa(s);
        }""", [WIDTH, 2 * ROW + GAP])
        browser.close()
    img = np.asarray(Image.open(io.BytesIO(base64.b64decode(src))).convert("RGB"))
    frames = ((np.arange(WIDTH) + 0.5) * vocab.n_frames / WIDTH).astype(int)
    head = int((second + 0.5) * WIDTH / vocab.n_frames)
    seg = table[frames, 1]
    keep = np.abs(np.arange(WIDTH) - head) > 1  # the playhead's columns
    keep_p = keep.copy()
    keep_p[1:] &= seg[1:] == seg[:-1]  # and the boundary ticks on the primitive bar
    for row, colours, keep_row in ((ROW // 2, prim, keep_p), (ROW + GAP + ROW // 2, beh, keep)):
        want, got = colours[frames], img[row]
        grey = np.all(want == UNASSIGNED_COLOUR, axis=1)
        np.testing.assert_array_equal(got[keep_row & ~grey], want[keep_row & ~grey])
        # Unassigned frames are striped grey.
        assert np.isin(got[keep_row & grey], [UNASSIGNED_COLOUR, STRIPE]).all()
    assert np.all(img[:, head] == 0)  # the playhead sits on the frame PageDown went to


def test_a_boundary_moved_in_the_viewer_rederives_and_undoes(server, derived):
    """Seek to a frame with the timeline's frame box, move the nearest boundary there: the
    stored segmentation changes and the vocabulary is derived again; Undo restores it."""
    import httpx

    url = f"{server}/api/sessions/{derived}/vocabulary"
    before = httpx.get(url, timeout=30).json()["segments"]
    start = before[2]["start"]
    target = start + max(2, (before[2]["end"] - start) // 3)  # inside segment 2
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(viewer_of(server, derived))
        page.get_by_text(re.compile(r"^frame \d+ of \d+")).first.wait_for(timeout=60_000)
        page.keyboard.press("Space")  # pause
        box = page.locator("input.mantine-NumberInput-input").first  # the Frame slider's
        box.click()
        box.fill(str(target))
        box.press("Enter")
        page.get_by_text(re.compile(rf"^frame {target} of")).first.wait_for(timeout=10_000)
        page.get_by_role("button", name="Move the nearest boundary to the playhead").click()
        deadline = time.monotonic() + 60
        while httpx.get(url, timeout=30).json()["segments"][2]["start"] != target:
            assert time.monotonic() < deadline, "the boundary did not move"
            time.sleep(0.3)
        moved = httpx.get(url, timeout=30).json()
        assert moved["history"][-1]["resegmented"] is True
        assert moved["segments"][1]["end"] == target and len(moved["segments"]) == len(before)
        page.get_by_role("button", name="Undo").click()
        deadline = time.monotonic() + 60
        while httpx.get(url, timeout=30).json()["segments"] != before:
            assert time.monotonic() < deadline, "undo did not restore the segmentation"
            time.sleep(0.3)
        browser.close()


def test_a_session_of_two_motions_shows_each_with_its_timeline(server, tmp_path):
    """86_01 and 86_09 uploaded together: one session, its motions listed, each with a
    timeline of its segments once derived, its own labels, and the viewer can colour the
    embedding by motion."""
    shots = os.environ.get("P2V_SCREENSHOTS")
    data = ROOT / "tests" / "data" / "cmu86"
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 700})
        page.goto(server + "/")
        page.set_input_files("#files", [str(DEMO / "86_01.amc"), str(data / "86_09.amc"),
                                        str(DEMO / "86.asf")])
        page.fill("#name", "two CMU trials")
        page.click("#upload-button")
        row = page.locator("tr[data-session]", has_text="two CMU trials")
        row.wait_for(timeout=30_000)
        items = row.locator("ol.motions li")
        assert items.count() == 2
        assert items.nth(1).get_attribute("data-motion") == "86_09.amc"
        assert "2 motions" in row.locator("[data-field=motion]").inner_text()
        row.locator("button[data-action=derive]").click()
        row.locator("[data-state=derived]").wait_for(timeout=180_000)
        sid = row.get_attribute("data-session")
        v = get_json(f"{server}/api/sessions/{sid}/vocabulary")
        per_file = [sum(g["file"] == f for g in v["segments"]) for f in (0, 1)]
        for i in (0, 1):  # drawn when the vocabulary has arrived
            strip = row.locator(f"[data-timeline='{v['files'][i]['name']}'] .segment")
            strip.first.wait_for(timeout=30_000)
            assert strip.count() == per_file[i]
        link = items.nth(1).locator("a[data-download=labels-file]")
        assert "file=86_09.amc" in link.get_attribute("href")
        if shots:
            page.screenshot(path=str(Path(shots) / "collection-session.png"))
        with page.expect_popup() as popup:
            row.locator("a[data-action=viewer]").click()
        viewer = popup.value
        viewer.get_by_text(re.compile(r"^P0 ")).first.wait_for(timeout=60_000)
        viewer.get_by_label("Colour by").click()
        viewer.get_by_role("option", name="motion").click()
        viewer.get_by_text(re.compile(r"M1 86_09\.amc")).first.wait_for(timeout=30_000)
        browser.close()
