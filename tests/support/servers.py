"""Servers on 127.0.0.1 that tests and benchmarks start: HTTP with Range requests, and S3 (moto).

Both count the bytes of the response bodies they send, so that a test can compare the bytes a
lazy read fetched with the bytes its frames occupy.  Each runs in a thread of this process and
stops when its ``with`` block ends.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

RANGE = re.compile(r"bytes=(\d+)-(\d*)$")


@dataclass
class Served:
    """What a server sent: body bytes and requests (GETs), by path."""

    bytes_sent: int = 0
    requests: list[tuple[str, str]] = field(default_factory=list)  # (path, Range header or "")
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, path: str, header: str, count: int) -> None:
        with self.lock:
            self.bytes_sent += count
            self.requests.append((path, header))

    def add_bytes(self, count: int) -> None:
        with self.lock:
            self.bytes_sent += count

    def reset(self) -> None:
        with self.lock:
            self.bytes_sent, self.requests = 0, []


class RangeServer:
    """An HTTP server of in-memory files that honours ``Range: bytes=a-b`` (206 Partial Content).

    ``files`` maps URL paths (``/study/a.c3d``) to their bytes; a path not there is 404.  A file
    listed in ``cut`` is served with a Content-Length it does not keep: the connection closes
    after that many bytes of the body (a download cut short).
    """

    def __init__(self, files: dict[str, bytes], *, cut: dict[str, int] | None = None) -> None:
        self.files, self.cut, self.served = files, cut or {}, Served()
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args: Any) -> None:  # quiet
                pass

            def do_HEAD(self) -> None:
                self.reply(body=False)

            def do_GET(self) -> None:
                self.reply(body=True)

            def reply(self, *, body: bool) -> None:
                path = self.path.split("?", 1)[0]
                data = server.files.get(path)
                if data is None:
                    self.send_response(404)
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                    return
                header = self.headers.get("Range", "")
                start, stop, status = 0, len(data), 200
                match = RANGE.match(header)
                if match:
                    start = int(match.group(1))
                    stop = min(len(data), int(match.group(2)) + 1) if match.group(2) else len(data)
                    status = 206
                self.send_response(status)
                self.send_header("Content-Length", str(stop - start))
                self.send_header("Accept-Ranges", "bytes")
                if status == 206:
                    self.send_header("Content-Range", f"bytes {start}-{stop - 1}/{len(data)}")
                self.end_headers()
                if not body:
                    return
                chunk = data[start:stop]
                if path in server.cut:
                    chunk = chunk[: server.cut[path]]
                    self.close_connection = True
                server.served.add(path, header, len(chunk))  # before it is sent: the client cannot have it sooner
                self.wfile.write(chunk)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"

    def __enter__(self) -> RangeServer:
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


class _Counting:
    """WSGI middleware: counts the body bytes of GET responses."""

    def __init__(self, app: Any, served: Served) -> None:
        self.app, self.served = app, served

    def __call__(self, environ: dict[str, Any], start_response: Any) -> Iterator[bytes]:
        body = self.app(environ, start_response)
        counted = environ.get("REQUEST_METHOD") == "GET"
        if counted:
            self.served.add(environ.get("PATH_INFO", ""), environ.get("HTTP_RANGE", ""), 0)
        try:
            for chunk in body:
                if counted:  # counted before it is sent: the client cannot have it sooner
                    self.served.add_bytes(len(chunk))
                yield chunk
        finally:
            close = getattr(body, "close", None)
            if close is not None:
                close()


@contextlib.contextmanager
def s3_server() -> Iterator[tuple[dict[str, Any], Served]]:
    """moto's S3 server on 127.0.0.1 (a free port): the s3fs ``storage_options`` that reach it,
    and the count of what it served.  Credentials are given, and the instance-metadata lookup is
    disabled, so that botocore asks nothing of any other address."""
    from moto.server import DomainDispatcherApplication, create_backend_app
    from werkzeug.serving import WSGIRequestHandler, make_server

    class Quiet(WSGIRequestHandler):
        def log_request(self, *args: Any) -> None:
            pass

    served = Served()
    app = _Counting(DomainDispatcherApplication(create_backend_app), served)
    httpd = make_server("127.0.0.1", 0, app, threaded=True, request_handler=Quiet)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    endpoint = f"http://127.0.0.1:{httpd.server_port}"
    saved = {k: os.environ.get(k) for k in ("AWS_EC2_METADATA_DISABLED", "AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY")}
    os.environ.update(AWS_EC2_METADATA_DISABLED="true", AWS_ACCESS_KEY_ID="testing", AWS_SECRET_ACCESS_KEY="testing")
    options = {
        "key": "testing",
        "secret": "testing",
        "endpoint_url": endpoint,
        "client_kwargs": {"region_name": "eu-west-1"},  # not us-east-1: buckets there take no location
        "skip_instance_cache": True,
    }
    try:
        yield options, served
    finally:
        httpd.shutdown()
        httpd.server_close()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
