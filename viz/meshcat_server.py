"""A meshcat server on a chosen web port, run as a subprocess, with a Visualizer connected.

meshcat's own launcher (``meshcat.servers.zmqserver``) takes no web port and moves on silently
when its default is taken; ``MeshcatServer(port=P)`` serves on P, or on the next free port and
says so (``moved_from``). Run as a script, this module is the server process itself.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import selectors
import socket
import subprocess
import sys
import tempfile
import time

DEFAULT_PORT = 7000
"""meshcat's usual web port."""
HOST = "127.0.0.1"
PORT_ATTEMPTS = 100
"""How many ports after the requested one are tried."""
START_TIMEOUT = 30.0
"""Seconds to wait for the server process to report its URLs."""


def port_is_free(port: int, host: str = HOST) -> bool:
    """Can a server listen on ``port``? (Same socket options as tornado: SO_REUSEADDR.)"""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
            s.listen(1)
        except OSError:
            return False
    return True


def next_free_port(port: int, host: str = HOST) -> int:
    """``port`` if free, else the first free one after it (``PORT_ATTEMPTS`` tries)."""
    for candidate in range(port, min(port + PORT_ATTEMPTS, 65536)):
        if port_is_free(candidate, host):
            return candidate
    raise RuntimeError(f"no free port in [{port}, {port + PORT_ATTEMPTS}) on {host}")


def any_free_port(host: str = HOST) -> int:
    """A port the operating system says is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class MeshcatServer:
    """A meshcat server process and a ``meshcat.Visualizer`` talking to it; close when done.

    ``port`` None serves on any free port (for writing static HTML); otherwise on ``port`` or,
    when it is taken, the next free one (``moved_from`` is then the requested port).
    """

    def __init__(self, port: int | None = DEFAULT_PORT, host: str = HOST) -> None:
        import meshcat

        if port is not None and not 0 < port < 65536:
            raise ValueError(f"port must be in 1..65535, got {port}")
        self.host = host
        self.port = any_free_port(host) if port is None else next_free_port(port, host)
        self.moved_from = port if port is not None and port != self.port else None
        """The requested port when it was in use, else None."""
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 (closed in close())
        self._proc = subprocess.Popen(
            [sys.executable, "-u", "-P", os.path.abspath(__file__), "--host", host,
             "--port", str(self.port), "--zmq-port", str(any_free_port(host))],
            stdout=subprocess.PIPE, stderr=self._log, start_new_session=True)
        try:
            urls = self._read_urls()
            self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                self.vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        except BaseException:
            self.close()
            raise

    def _read_urls(self) -> dict[str, str]:
        """The ``zmq_url=`` and ``web_url=`` lines the server prints first (raw reads: a
        buffered readline would hide the second line from ``select``)."""
        fd = self._proc.stdout.fileno()  # type: ignore[union-attr]
        sel = selectors.DefaultSelector()
        sel.register(fd, selectors.EVENT_READ)
        deadline = time.monotonic() + START_TIMEOUT
        text, urls = b"", {}
        try:
            while not {"zmq_url", "web_url"} <= urls.keys():
                if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                    raise RuntimeError(f"the meshcat server did not start within "
                                       f"{START_TIMEOUT} s")
                chunk = os.read(fd, 4096)
                if not chunk:
                    self._log.seek(0)
                    err = self._log.read().decode(errors="replace").strip().splitlines()
                    raise RuntimeError(f"the meshcat server exited (code {self._proc.wait()}): "
                                       f"{err[-1] if err else 'no output'}")
                text += chunk
                for line in text.decode(errors="replace").split("\n")[:-1]:  # whole lines
                    key, _, value = line.strip().partition("=")
                    if key in ("zmq_url", "web_url") and value:
                        urls[key] = value
        finally:
            sel.close()
        return urls

    @property
    def running(self) -> bool:
        return self._proc.poll() is None

    def close(self) -> None:
        """Stop the server process (terminate, then kill after 5 s)."""
        vis = getattr(self, "vis", None)
        if vis is not None:
            vis.window.zmq_socket.close(linger=0)
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        if self._proc.stdout:
            self._proc.stdout.close()
        self._log.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def main(argv: list[str] | None = None) -> None:
    """The server process: meshcat's ZMQ/websocket bridge on the given ports."""
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--host", default=HOST)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--zmq-port", type=int, required=True)
    args = parser.parse_args(argv)
    bridge = ZMQWebSocketBridge(zmq_url=f"tcp://{args.host}:{args.zmq_port}", host=args.host,
                                port=args.port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stdout = sys.stderr  # nobody reads stdout any more: a full pipe would block the server
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


if __name__ == "__main__":
    main()
