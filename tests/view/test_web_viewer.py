"""rehabflow view REC.mcap --web in a real browser: Debian's headless Chromium (installed by
.ci/run) loads the web viewer served on 127.0.0.1, connects to the loopback gRPC server, and
a screenshot shows the plotted signals (its pixels are checked, not only that it exists).

Chromium runs with every host but 127.0.0.1 unresolvable (the viewer tries a few sites, which
fail harmlessly) and a software WebGL (SwiftShader); loading the 43 MB viewer takes ~20–30 s.
"""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from PIL import Image

from pipeline.view.webviewer import WASM_MAGIC, viewer_files

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1"]
#: rows of the 1280 × 900 page where the first panel (EMG raw) and the α panel plot
EMG_RAW_ROWS, ALPHA_ROWS = slice(95, 200), slice(550, 655)


def test_the_viewer_files_come_out_of_the_wheel_whole():
    files = viewer_files()
    assert files["re_viewer_bg.wasm"].startswith(WASM_MAGIC) and len(files["re_viewer_bg.wasm"]) > 10e6
    assert b"re_viewer.js" in files["index.html"] and files["index.html"].rstrip().endswith(b"</html>")
    assert files["re_viewer.js"].startswith(b"let wasm_bindgen") and b"__wbg_init" in files["re_viewer.js"]


def colored(image: np.ndarray, rows: slice) -> int:
    """Pixels of a plot's colours (saturated) in a band of rows: the grid and text are grey."""
    band = image[rows].astype(int)
    return int(((band.max(axis=2) - band.min(axis=2)) > 80).sum())


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed (.ci/run installs it)")
def test_a_browser_shows_the_recording_served_on_loopback(tmp_path):
    from playwright.sync_api import sync_playwright
    server = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "view", str(SAMPLE), "--web", "--web-port", "0",
                               "--serve-seconds", "240"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=tmp_path, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    try:
        line = server.stdout.readline()
        assert line.startswith("open http://127.0.0.1:"), line + server.stderr.read()
        url = line.split()[1]
        assert "url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A" in url
        assert "7 signals in 6 panels" in server.stdout.readline()
        listening = [c.laddr for c in psutil.Process(server.pid).net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN]
        assert len(listening) >= 2 and all(addr.ip == "127.0.0.1" for addr in listening), listening
        shot = tmp_path / "viewer.png"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(url)
            deadline, image = time.monotonic() + 150, None
            while time.monotonic() < deadline:
                time.sleep(3)
                page.screenshot(path=str(shot))
                image = np.asarray(Image.open(shot).convert("RGB"))
                if colored(image, EMG_RAW_ROWS) > 1000 and colored(image, ALPHA_ROWS) > 500:
                    break
            browser.close()
        assert image is not None and image.shape == (900, 1280, 3)
        # the raw EMG is drawn across its panel (bursts and rest), α too, in the plot colours
        assert colored(image, EMG_RAW_ROWS) > 1000, f"no EMG trace in the screenshot {shot}"
        assert colored(image, ALPHA_ROWS) > 500, f"no α trace in the screenshot {shot}"
        columns = np.flatnonzero(((image[EMG_RAW_ROWS].astype(int).max(axis=2)
                                   - image[EMG_RAW_ROWS].astype(int).min(axis=2)) > 80).any(axis=0))
        assert columns.max() - columns.min() > 600      # the trace spans the panel's width
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            assert server.wait(timeout=20) == 0
        finally:
            if server.poll() is None:
                server.kill()
