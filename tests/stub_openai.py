"""A stub OpenAI-compatible server for the bad-input corpus (tests/test_bad_inputs_corpus.py): each mode in
the URL's first path part answers with one kind of broken reply (HTTP errors, non-JSON, refusals with escape
codes, deep or huge bodies, a slow answer)."""
from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

ESC = "\x1b"

REPLIES: dict[str, tuple[int, bytes, float]] = {  # mode → (status, body, delay s)
    "down": (0, b"", 0.0),
    "http401": (401, b'{"error": "no key"}', 0.0), "http403": (403, b"{}", 0.0), "http404": (404, b"nope", 0.0),
    "http429": (429, b"{}", 0.0), "http500": (500, b"oops", 0.0), "http503": (503, b"", 0.0),
    "html": (200, b"<html>hello</html>", 0.0), "empty": (200, b"", 0.0), "not-utf8": (200, b"\xff\xfe\x00", 0.0),
    "no-choices": (200, b'{"id": 1}', 0.0), "choices-empty": (200, b'{"choices": []}', 0.0),
    "content-null": (200, b'{"choices": [{"message": {"content": null}}]}', 0.0),
    "content-list": (200, b'{"choices": [{"message": {"content": [1, 2]}}]}', 0.0),
    "content-prose": (200, json.dumps({"choices": [{"message": {"content": "I think you should pour."}}]}).encode(), 0.0),
    "content-bad-steps": (200, json.dumps({"choices": [{"message": {"content": '{"steps": [{"op": "fly"}]}'}}]}).encode(), 0.0),
    "content-deep": (200, json.dumps({"choices": [{"message": {"content": "[" * 100000 + "]" * 100000}}]}).encode(), 0.0),
    "refusal-escapes": (200, json.dumps({"choices": [{"message": {"content": json.dumps(
        {"steps": [], "refusal": f"{ESC}[31mNO{ESC}[0m{ESC}]0;pwned\x07 I will not"})}}]}).encode(), 0.0),
    "deep-json": (200, b"[" * 200000 + b"]" * 200000, 0.0),
    "huge": (200, b'{"choices": [{"message": {"content": "' + b"x" * (5 << 20) + b'"}}]}', 0.0),
    "slow": (200, b"{}", 4.0),
}


class _Stub(BaseHTTPRequestHandler):
    def do_POST(self) -> None:  # noqa: N802
        self.rfile.read(int(self.headers.get("Content-Length", 0)))
        status, body, delay = REPLIES.get(self.path.split("/")[1], (500, b"", 0.0))
        time.sleep(delay)
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        try:
            self.wfile.write(body)
        except OSError:
            pass

    def log_message(self, *a: Any) -> None:
        pass


def start() -> int:
    """Serve the stub on 127.0.0.1 in a daemon thread → its port. `/<mode>/v1/...` answers as REPLIES[mode]."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Stub)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server.server_address[1]
