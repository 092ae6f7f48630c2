"""client/python/cep_stream.py (run with Debian's /usr/bin/python3 and the generated stubs)
against cep-echo-server and against cep-server with a real model: one verdict line per frame,
in order; the exit codes and messages of an unreachable server and of a bad recording.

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
from servers import classifier_server, closed_port, echo_server, make_registry  # noqa: E402

BIN_DIR = pathlib.Path(sys.argv.pop(1) if len(sys.argv) > 1 else "build/bin")
STUBS = pathlib.Path(sys.argv.pop(1) if len(sys.argv) > 1 else "build/python")
CLIENT = ROOT / "client" / "python" / "cep_stream.py"
DEBIAN_PYTHON = "/usr/bin/python3"  # the one with python3-grpcio
LABELS = {"none", "task_contact", "control_contact", "collision"}
REACTIONS = {"continue", "compliant", "stop", "retract"}


def stream(*args):
    return subprocess.run([DEBIAN_PYTHON, str(CLIENT), "--stubs", str(STUBS), *args],
                          capture_output=True, text=True, timeout=120)


def verdict_lines(stdout):
    return [line.split("\t") for line in stdout.splitlines() if not line.startswith("#")]


class StreamTestCase(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory(prefix="cep_stream_test_")
        self.folder = pathlib.Path(self.dir.name)
        self.recording = self.folder / "short.csv"
        lines = (ROOT / "data" / "samples" / "test_collision.csv").read_text().splitlines()
        header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
        self.frames = 1203
        self.recording.write_text("\n".join(lines[:header + 1 + self.frames]) + "\n")

    def tearDown(self):
        self.dir.cleanup()


class AgainstEcho(StreamTestCase):
    def test_every_frame_gets_one_verdict_line_in_order(self):
        with echo_server(BIN_DIR, self.folder / "echo.log") as echo:
            r = stream("--server", echo.address, "--batch", "10", str(self.recording))
        self.assertEqual(r.returncode, 0, r.stderr)
        verdicts = verdict_lines(r.stdout)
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
        bad = self.folder / "bad.csv"
        bad.write_text("# kind: free_air\nt,tau1\n0,1.5\n0.002,oops\n")
        r = stream("--server", "127.0.0.1:1", str(bad))
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn(f"{bad}:4: not a number", r.stderr)


class AgainstCepServer(StreamTestCase):
    """The real server with a 500 Hz TBM model trained on the bundled samples."""

    @classmethod
    def setUpClass(cls):
        cls.registry_dir = tempfile.TemporaryDirectory(prefix="cep_stream_registry_")
        cls.registry = make_registry(BIN_DIR, ROOT, cls.registry_dir.name)

    @classmethod
    def tearDownClass(cls):
        cls.registry_dir.cleanup()

    def test_a_held_out_recording_gets_a_verdict_per_frame_from_the_active_model(self):
        with classifier_server(BIN_DIR, self.registry, self.folder / "server.log") as server:
            r = stream("--server", server.address, "--batch", "16", str(self.recording))
        self.assertEqual(r.returncode, 0, r.stderr)
        verdicts = verdict_lines(r.stdout)
        self.assertEqual(len(verdicts), self.frames)
        self.assertEqual([int(v[0]) for v in verdicts], list(range(1, self.frames + 1)))
        self.assertTrue(all(v[2] in LABELS and v[3] in REACTIONS and v[4] == "1" and len(v) == 5 for v in verdicts),
                        "labels and reactions are class and reaction names, version 1 made every verdict, no error")
        self.assertRegex(r.stdout, r"# opened session \S+: model version 1 \(tbm\), window \d+ samples, 27 columns")
        self.assertRegex(r.stdout, rf"# summary: frames {self.frames}, verdicts {self.frames}, rejected 0, dropped 0")

    def test_a_refused_open_exits_1_with_the_servers_status(self):
        with classifier_server(BIN_DIR, self.registry, self.folder / "server.log") as server:
            r = stream("--server", server.address, "--rate-hz", "1000", str(self.recording))
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertRegex(r.stderr, rf"server {re.escape(server.address)}: INVALID_ARGUMENT: cep: .*500")


if __name__ == "__main__":
    unittest.main(verbosity=2)
