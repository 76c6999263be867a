"""The rerun web viewer, served from this process on 127.0.0.1 (unless told otherwise), for a
tablet or laptop beside the patient.

rerun's own web server (`rr.serve_web_viewer`, `rerun --serve-web`) listens on every interface
and its Python API has no bind option, so the viewer's files are served here. The rerun-sdk
wheel carries them inside its extension module (rerun_bindings), one after the other: the
viewer page (index.html), favicon.ico, apple-touch-icon.png, sw.js, re_viewer.js (the
wasm-bindgen loader) and re_viewer_bg.wasm. They are found by their contents: the WebAssembly
module from its magic number, its end from its section sizes (the format states them); the
loader just before it, from its first statement; the page from its doctype, the one that loads
re_viewer.js. A wheel whose files cannot be found so is refused with a clear error (the wheel
may instead ship them as rerun/web_viewer.zip, which is used then). The page connects to the
gRPC server given in its `?url=` (a loopback-bound GrpcServerSink, pipeline/view/sinks.py).
"""
from __future__ import annotations

import importlib.util
import mmap
import threading
import zipfile
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import quote

from ..errors import UserError

WASM_MAGIC = b"\x00asm\x01\x00\x00\x00"
LOADER_START = b"let wasm_bindgen = (function(exports) {"
TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
         ".wasm": "application/wasm", ".ico": "image/x-icon", ".png": "image/png"}


def viewer_files() -> dict[str, bytes]:
    """The web viewer's files, by name: index.html, re_viewer.js, re_viewer_bg.wasm."""
    import rerun    # here: only the web viewer needs rerun's files
    archive = Path(rerun.__file__).parent / "web_viewer.zip"
    if archive.is_file():
        with zipfile.ZipFile(archive) as z:
            return {Path(n).name: z.read(n) for n in z.namelist() if not n.endswith("/")}
    spec = importlib.util.find_spec("rerun_bindings")
    module = next(iter(Path(list(spec.submodule_search_locations)[0]).glob("rerun_bindings*.so")), None) \
        if spec is not None and spec.submodule_search_locations else None
    if module is None:
        raise UserError("the rerun web viewer is not installed (rerun_bindings not found)",
                        hint="pip install 'rerun-sdk>=0.41,<0.42'")
    with open(module, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        return _embedded_files(data, module)


def _embedded_files(data, module: Path) -> dict[str, bytes]:
    wasm_start = data.find(WASM_MAGIC)
    wasm_end = _wasm_end(data, wasm_start) if wasm_start >= 0 else -1
    loader = data.rfind(LOADER_START, 0, wasm_start) if wasm_start >= 0 else -1
    page = _page(data, loader)
    if min(wasm_start, wasm_end, loader) < 0 or page is None:
        raise UserError(f"cannot find the web viewer in {module.name} of this rerun-sdk",
                        hint="view with the native viewer (rehabflow view REC.mcap) or save an .rrd "
                             "(rehabflow export REC.mcap --format rrd)")
    return {"index.html": page, "re_viewer.js": bytes(data[loader:wasm_start]),
            "re_viewer_bg.wasm": bytes(data[wasm_start:wasm_end])}


def _wasm_end(data, start: int) -> int:
    """Where the WebAssembly module starting at `start` ends: after its last section (each is
    an id byte 0–12 and a LEB128 size); -1 if it does not parse."""
    pos = start + len(WASM_MAGIC)
    sections = 0
    while pos < len(data) and data[pos] <= 12:
        size, shift, pos = 0, 0, pos + 1
        while True:
            if pos >= len(data) or shift > 35:
                return -1
            byte = data[pos]
            pos += 1
            size |= (byte & 0x7F) << shift
            shift += 7
            if not byte & 0x80:
                break
        pos += size
        sections += 1
    return pos if sections and pos <= len(data) else -1


def _page(data, before: int) -> bytes | None:
    """The viewer's page: the last HTML document before the loader that loads re_viewer.js."""
    if before < 0:
        return None
    for doctype in (b"<!doctype html>", b"<!DOCTYPE html>"):
        at = data.rfind(doctype, 0, before)
        while at >= 0:
            end = data.find(b"</html>", at, before)
            if end >= 0 and b"re_viewer.js" in data[at:end]:
                return bytes(data[at:end + len(b"</html>")]) + b"\n"
            at = data.rfind(doctype, 0, at)
    return None


class WebViewer:
    """An HTTP server of the web viewer's files on (bind, port), in a thread of its own."""

    def __init__(self, bind: str = "127.0.0.1", port: int = 0):
        files = viewer_files()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):       # noqa: N802 (the http.server spelling)
                name = self.path.split("?", 1)[0].lstrip("/") or "index.html"
                body = files.get(name)
                if body is None:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", TYPES.get(Path(name).suffix, "application/octet-stream"))
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):    # quiet: the command prints what matters
                pass

        try:
            self.server = ThreadingHTTPServer((bind, port), Handler)
        except OSError as exc:
            raise UserError(f"cannot serve the web viewer on {bind}:{port}: {exc.strerror}",
                            hint="choose another --web-port (0: a free one)") from None
        self.bind, self.port = bind, self.server.server_address[1]
        self._thread = threading.Thread(target=self.server.serve_forever, name="rehabflow-web-viewer", daemon=True)
        self._thread.start()

    def url(self, grpc_url: str) -> str:
        host = "127.0.0.1" if self.bind in ("0.0.0.0", "::", "") else self.bind
        return f"http://{host}:{self.port}/?url={quote(grpc_url, safe='')}"

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
