"""The servers of the load and client tests as child processes on 127.0.0.1: the echo anchor
(`cep-echo-server`) and the classifier server (`cep-server`) on a registry made here with
`cep-trainer` from the bundled samples."""
import pathlib
import re
import signal
import socket
import subprocess
import threading


class ServerProcess:
    """Starts `argv`, learns the address from its "NAME: listening on HOST:PORT" stdout line,
    stops it with SIGTERM. A thread keeps reading stdout (cep-server logs there too), so the child
    never blocks on a full pipe; stderr goes to the file `log`."""

    def __init__(self, argv, name, log):
        self.name = name
        self.log = open(log, "w")
        self.process = subprocess.Popen([str(a) for a in argv], stdout=subprocess.PIPE, stderr=self.log, text=True)
        self.lines = []
        self.found = threading.Event()
        self.address = None
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        if not self.found.wait(timeout=20):
            self.process.kill()
            self.process.wait()
            self.reader.join(timeout=10)
            self.log.close()
            raise RuntimeError(f"{name} did not report its address within 20 s; stdout: {self.lines!r}; stderr: "
                               f"{pathlib.Path(log).read_text()}")

    def _read(self):
        pattern = re.compile(rf"{re.escape(self.name)}: listening on (\S+:\d+)$")
        for line in self.process.stdout:
            self.lines.append(line)
            match = pattern.match(line.strip())
            if match and not self.found.is_set():
                self.address = match.group(1)
                self.found.set()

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
            raise RuntimeError(f"{self.name} did not exit within 10 s of SIGTERM")
        finally:
            self.reader.join(timeout=10)
            self.process.stdout.close()
            self.log.close()
        return code

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.process.poll() is None:
            self.stop()


def echo_server(bin_dir, log):
    """`cep-echo-server --listen 127.0.0.1:0`."""
    return ServerProcess([pathlib.Path(bin_dir) / "cep-echo-server", "--listen", "127.0.0.1:0"], "cep-echo-server", log)


def classifier_server(bin_dir, registry, log):
    """`cep-server` on `registry`, gRPC on 127.0.0.1:0, no HTTP port."""
    return ServerProcess([pathlib.Path(bin_dir) / "cep-server", "--registry", registry, "--listen", "127.0.0.1:0",
                          "--http", ""], "cep-server", log)


def make_registry(bin_dir, source_dir, folder):
    """A registry in `folder` with an active TBM model (500 Hz) trained on data/samples by
    `cep-trainer` (3 folds; the quality gate is off: the samples are too few for it)."""
    db = pathlib.Path(folder) / "cep.db"
    r = subprocess.run([str(pathlib.Path(bin_dir) / "cep-trainer"), "--registry", str(db), "train", "--recordings",
                        str(pathlib.Path(source_dir) / "data" / "samples"), "--method", "tbm", "--folds", "3",
                        "--min-grouped-recall", "0", "--activate", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"cep-trainer train failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return db


def closed_port():
    """A loopback port nobody listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
