"""`cep-echo-server --listen 127.0.0.1:0` as a child process for the load and client tests."""
import pathlib
import re
import select
import signal
import socket
import subprocess
import time


class EchoServer:
    """Starts the echo server, learns its address from the "listening on" line, stops it with SIGTERM."""

    def __init__(self, bin_dir):
        self.process = subprocess.Popen([str(pathlib.Path(bin_dir) / "cep-echo-server"), "--listen", "127.0.0.1:0"],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.address = None
        deadline = time.monotonic() + 20
        line = ""
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.process.stdout], [], [], 0.1)
            if ready:
                line = self.process.stdout.readline()
                match = re.match(r"cep-echo-server: listening on (\S+:\d+)$", line.strip())
                if match:
                    self.address = match.group(1)
                    return
                if not line:
                    break
        self.process.kill()
        raise RuntimeError(f"cep-echo-server did not report its address within 20 s (last line {line!r})")

    @property
    def pid(self):
        return self.process.pid

    def stop(self):
        """SIGTERM; returns the exit code (waits up to 10 s, then kills)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            code = self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            raise RuntimeError("cep-echo-server did not exit within 10 s of SIGTERM")
        self.process.stdout.close()
        self.process.stderr.close()
        return code

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.process.poll() is None:
            self.stop()


def closed_port():
    """A loopback port nobody listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
