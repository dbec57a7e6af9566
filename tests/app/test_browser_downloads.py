"""In headless Chromium: what the sessions page downloads (the vocabulary as one .npz the
CLI reads, its labels, the motion and synthesised motions as BVH), a capture whose derive
failed, and /docs without internet. Each test starts ``p2v serve`` as in test_browser.py."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path
from urllib.parse import urlsplit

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
    proc, base, _ = start_server(tmp_path_factory.mktemp("downloads") / "sessions")
    yield base
    proc.terminate()
    proc.wait(timeout=20)


def download(page, selector: str, folder: Path) -> Path:
    """Click the link ``selector`` and save what the browser downloads under its name."""
    with page.expect_download() as dl:
        page.click(selector)
    path = folder / dl.value.suggested_filename
    dl.value.save_as(path)
    return path


def test_the_page_downloads_a_vocabulary_the_cli_reads_and_the_motions(server, tmp_path):
    from app.api.routes.downloads import download_name
    from core.io import load_motion
    from core.vocab.vocabulary import load_vocabulary

    name = "CMU <i>86_01</i>"  # shown as text, never as markup
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        alerts: list[str] = []  # the page alerts on a refused request
        page.on("dialog", lambda d: (alerts.append(d.message), d.dismiss()))
        page.goto(server + "/")
        page.set_input_files("#files", [str(DEMO / "86_01.amc"), str(DEMO / "86.asf")])
        page.fill("#name", name)
        page.click("#upload-button")
        row = page.locator("tr[data-session]")
        row.wait_for(timeout=30_000)
        assert row.locator(".name").inner_text() == name and row.locator("i").count() == 0
        # What the session is, before derivation: 4579 frames at 120 fps.
        assert row.locator("[data-field=motion]").inner_text() == \
            "38.2 s · 4579 frames · 120 fps"
        assert row.locator("progress").count() == 0  # nothing runs: no progress bar
        assert row.locator("a[data-download=motion]").inner_text() == "Motion BVH"
        page.click("button[data-action=derive]")
        page.wait_for_selector("[data-state=derived]", timeout=120_000)
        assert row.locator("progress").count() == 0
        sid = row.get_attribute("data-session")
        vocab = get_json(f"{server}/api/sessions/{sid}/vocabulary")
        np_, nb = len(vocab["primitives"]), len(vocab["behaviors"])
        assert row.locator("[data-field=vocabulary]").inner_text() == \
            f"{np_} primitives · {nb} behaviours"

        # The vocabulary: one .npz, which loads alone and drives p2v synthesize.
        npz = download(page, "a[data-download=vocabulary]", tmp_path)
        assert npz.name == download_name(name, "-vocabulary.npz")
        v = load_vocabulary(npz)
        assert (v.n_primitives, v.n_behaviors) == (np_, nb)
        out = tmp_path / "skill.bvh"
        run = subprocess.run([sys.executable, "-m", "app", "synthesize", str(npz),
                              "--primitive", "0", "-o", str(out)], cwd=ROOT, check=False,
                             capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        assert load_motion(out).n_frames > 2
        js = download(page, "a[data-download=vocabulary_json]", tmp_path)
        assert load_vocabulary(js).n_segments == v.n_segments  # beside its .npz
        labels = download(page, "a[data-download=labels]", tmp_path).read_text()
        assert labels.splitlines()[0] == "frame,segment,primitive,behavior"
        assert len(labels.splitlines()) == 4579 + 1

        bvh = download(page, "a[data-download=motion]", tmp_path)
        assert bvh.name == download_name(name, ".bvh")
        motion = load_motion(bvh)
        assert (motion.n_frames, motion.fps) == (4579, 120.0)

        # Synthesise on the page, then download it.
        page.click("details[data-list=synthesized] summary")
        page.select_option("details[data-list=synthesized] select", "behavior:0")
        page.click("button[data-action=synthesize]")
        link = page.locator("a[data-download=synthesized]")
        link.first.wait_for(timeout=60_000)
        assert page.locator("details[data-list=synthesized] summary").inner_text() == \
            "Synthesised (1)"
        assert link.first.inner_text() == f"B0 {vocab['behaviors'][0]['name']}"
        synth = download(page, "a[data-download=synthesized]", tmp_path)
        assert synth.name.startswith(download_name(name, "-B0-")) and synth.suffix == ".bvh"
        assert load_motion(synth).n_frames > 2
        assert alerts == []
        browser.close()


def test_a_capture_whose_derive_fails_keeps_derive_viewer_and_bvh(server, tiny_session,
                                                                  tmp_path):
    from core.io import load_motion

    archive = tmp_path / "tiny.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for p in tiny_session.rglob("*"):
            if p.is_file():
                z.write(p, p.relative_to(tiny_session))
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        page.goto(server + "/")
        page.set_input_files("#files", [str(archive)])
        page.fill("#name", "tiny capture")
        page.click("#upload-button")
        row = page.locator("tr[data-session]", has_text="tiny capture")
        row.wait_for(timeout=60_000)
        assert row.locator("button[data-action=derive]").count() == 0  # nothing to derive yet
        row.locator("button[data-action=capture]").click()
        row.locator("[data-state=failed]").wait_for(timeout=180_000)
        # Four frames are too few: the derive failed, and the row says how long is enough.
        assert "needs at least" in row.locator("[data-field=error]").inner_text()
        hint = row.locator("[data-field=hint]").inner_text()
        assert hint.startswith("A vocabulary needs at least 6 segments") and "1.2 s" in hint
        assert row.locator("[data-field=motion]").inner_text().endswith("· 4 frames · 10 fps")
        # The session's outcome is written before its job shows as finished, so the row
        # can read "failed" one refresh before its buttons are free again.
        playwright.expect(row.locator("button[data-action=derive]")).to_be_enabled(
            timeout=30_000)
        assert row.locator("button[data-action=capture]").inner_text() == "Capture again"
        sid = row.get_attribute("data-session")
        viewer = row.locator("a[data-action=viewer]")
        assert urlsplit(viewer.get_attribute("href")).path == f"/api/sessions/{sid}/viewer"
        assert row.locator("a[data-download=vocabulary]").count() == 0
        assert row.locator("a[data-download=motion]").inner_text() == "Captured BVH"
        bvh = download(page, f"tr[data-session='{sid}'] a[data-download=motion]", tmp_path)
        assert bvh.name == "tiny capture.bvh"
        motion = load_motion(bvh)
        assert motion.n_frames == 4 and motion.skeleton is not None

        # The viewer opens the capture-only session and shows what the capture made.
        with page.expect_popup() as popup:
            viewer.click()
        view = popup.value
        view.get_by_text(re.compile("No vocabulary yet")).first.wait_for(timeout=60_000)
        view.get_by_text(re.compile(r"^4 frames captured")).first.wait_for(timeout=30_000)
        view.get_by_text(re.compile(r"^Frame \d+: ")).first.wait_for(timeout=30_000)
        canvas = view.locator("canvas").first
        first = canvas.screenshot()
        view.wait_for_timeout(1500)
        assert canvas.screenshot() != first, "the captured volumes do not play"
        browser.close()


def test_docs_render_without_internet(tmp_path):
    """Every request that would leave this machine is refused; /docs still shows the API,
    with and without a token."""
    proc, base, _ = start_server(tmp_path / "sessions", "--token", "T0k")
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page()
            outside: list[str] = []

            def offline(route):
                if urlsplit(route.request.url).hostname == "127.0.0.1":
                    route.continue_()
                else:
                    outside.append(route.request.url)
                    route.abort("internetdisconnected")

            page.route("**/*", offline)
            page.goto(f"{base}/docs?token=T0k")
            page.locator(".swagger-ui .info .title").wait_for(timeout=30_000)
            assert page.locator(".swagger-ui .info .title").inner_text().startswith("p2v")
            page.get_by_text("/api/sessions/{session_id}/vocabulary/download/arrays").first \
                .wait_for(timeout=10_000)
            assert page.get_by_text(re.compile(r"^/api/sessions/\{session_id\}/motion/"
                                               r"download$")).count() == 1
            assert outside == []
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_docs_without_a_token_render_offline(server):
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page()
        page.route(re.compile(r"^https?://(?!127\.0\.0\.1[:/])"), lambda r: r.abort())
        page.goto(f"{server}/docs")
        page.locator(".swagger-ui .info .title").wait_for(timeout=30_000)
        assert page.locator(".opblock").count() > 10
        browser.close()
