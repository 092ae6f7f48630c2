"""client/python/cep_stream.py (run with Debian's /usr/bin/python3 and the generated stubs)
against cep-echo-server: one verdict line per frame, in order; the exit codes and messages of
an unreachable server and of a bad recording.

Usage: cep_stream_test.py BIN_DIR STUBS_DIR [unittest args]
"""
import pathlib
import re
import subprocess
import sys
import tempfile
import unittest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "bench_load"))
from echo_process import EchoServer, closed_port  # noqa: E402

BIN_DIR = pathlib.Path(sys.argv.pop(1) if len(sys.argv) > 1 else "build/bin")
STUBS = pathlib.Path(sys.argv.pop(1) if len(sys.argv) > 1 else "build/python")
CLIENT = ROOT / "client" / "python" / "cep_stream.py"
DEBIAN_PYTHON = "/usr/bin/python3"  # the one with python3-grpcio


def stream(*args):
    return subprocess.run([DEBIAN_PYTHON, str(CLIENT), "--stubs", str(STUBS), *args],
                          capture_output=True, text=True, timeout=120)


class CepStreamTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory(prefix="cep_stream_test_")
        self.recording = pathlib.Path(self.dir.name) / "short.csv"
        lines = (ROOT / "data" / "samples" / "collision.csv").read_text().splitlines()
        header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
        self.frames = 1203
        self.recording.write_text("\n".join(lines[:header + 1 + self.frames]) + "\n")

    def tearDown(self):
        self.dir.cleanup()

    def test_every_frame_gets_one_verdict_line_in_order(self):
        with EchoServer(BIN_DIR) as echo:
            r = stream("--server", echo.address, "--batch", "10", str(self.recording))
        self.assertEqual(r.returncode, 0, r.stderr)
        verdicts = [line.split("\t") for line in r.stdout.splitlines() if not line.startswith("#")]
        self.assertEqual(len(verdicts), self.frames)
        self.assertEqual([int(v[0]) for v in verdicts], list(range(1, self.frames + 1)))
        self.assertEqual(verdicts[0][1:], ["0.000000", "task_contact", "continue", "1"])  # the echo's constants
        self.assertAlmostEqual(float(verdicts[-1][1]), (self.frames - 1) * 0.002, places=6)
        self.assertIn("# opened session echo-", r.stdout)
        self.assertRegex(r.stdout, rf"# summary: frames {self.frames}, verdicts {self.frames}, rejected 0, dropped 0")

    def test_an_unreachable_server_exits_1_with_the_status(self):
        address = f"127.0.0.1:{closed_port()}"
        r = stream("--server", address, "--timeout", "20", str(self.recording))
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertRegex(r.stderr, rf"server {re.escape(address)}: UNAVAILABLE: ")

    def test_a_bad_recording_exits_2_naming_file_and_line(self):
        bad = pathlib.Path(self.dir.name) / "bad.csv"
        bad.write_text("# kind: free_air\nt,tau1\n0,1.5\n0.002,oops\n")
        r = stream("--server", "127.0.0.1:1", str(bad))
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn(f"{bad}:4: not a number", r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
