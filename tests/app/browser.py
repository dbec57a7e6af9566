"""What the browser tests share: Chromium's path and flags, and ``p2v serve`` on free ports.

Importing it skips the importing module when Playwright or Chromium is missing (and fails
in CI, which must have both).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "sessions" / "demo"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--no-first-run", "--disable-component-update", "--disable-sync", "--disable-quic"]

playwright = pytest.importorskip("playwright.sync_api")
if not Path(CHROMIUM).exists():
    if os.environ.get("CI"):
        raise RuntimeError("CI needs Chromium for the browser test: apt-get install chromium")
    pytest.skip("no Chromium here (apt-get install chromium)", allow_module_level=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get_json(url: str):
    with urllib.request.urlopen(url, timeout=5) as r:
        return json.loads(r.read())


def start_server(folder: Path, *extra: str) -> tuple[subprocess.Popen, str, int]:
    """``p2v serve`` on free ports: the process, the API's base URL, the viewer's port."""
    port, vport = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--sessions", str(folder),
                             "--port", str(port), "--viewer-port", str(vport), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=ROOT)
    base = f"http://127.0.0.1:{port}"
    token = f"?token={extra[extra.index('--token') + 1]}" if "--token" in extra else ""
    deadline = time.monotonic() + 60
    while True:
        try:
            get_json(base + "/api/health" + token)
            return proc, base, vport
        except OSError:
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                raise RuntimeError("server did not start: "
                                   + proc.stdout.read().decode()) from None
            time.sleep(0.2)
