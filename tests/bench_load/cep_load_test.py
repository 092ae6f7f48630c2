"""cep-load against cep-echo-server over loopback: the JSON's counts, fields and percentiles,
and the clear errors for an unreachable server and a batch above the server's limit.

Usage: cep_load_test.py BIN_DIR [unittest args]
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from echo_process import EchoServer, closed_port  # noqa: E402

BIN_DIR = pathlib.Path(sys.argv.pop(1) if len(sys.argv) > 1 else "build/bin")
FIELDS = ["robots", "rate_hz", "seconds", "batch", "frames_sent", "verdicts", "dropped", "late_frames", "errors",
          "p50_us", "p99_us", "p999_us", "max_us", "server_cpu_s", "server_cpu_us_per_frame", "client_threads",
          "pinned_cpus"]


def run_load(*args, timeout=60):
    return subprocess.run([str(BIN_DIR / "cep-load"), *args], capture_output=True, text=True, timeout=timeout)


class CepLoadTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory(prefix="cep_load_test_")
        self.out = pathlib.Path(self.dir.name) / "out.json"

    def tearDown(self):
        self.dir.cleanup()

    def test_two_robots_at_200_hz_against_the_echo_server(self):
        with EchoServer(BIN_DIR) as echo:
            r = run_load("--server", echo.address, "--robots", "2", "--rate-hz", "200", "--seconds", "2",
                         "--server-pid", str(echo.pid), "--json", str(self.out))
            self.assertEqual(echo.stop(), 0, "the echo server exits cleanly on SIGTERM")
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads(self.out.read_text())
        for field in FIELDS:
            self.assertIn(field, report)
        expected = 2 * 200 * 2
        self.assertLessEqual(abs(report["frames_sent"] - expected), 0.1 * expected, report)
        self.assertEqual(report["verdicts"], report["frames_sent"])
        self.assertEqual(report["dropped"], 0)
        self.assertEqual(report["errors"], 0)
        self.assertEqual((report["robots"], report["rate_hz"], report["seconds"], report["batch"]), (2, 200, 2, 1))
        self.assertTrue(0 < report["p50_us"] <= report["p99_us"] <= report["p999_us"] <= report["max_us"], report)
        self.assertEqual(report["client_threads"], 3)
        self.assertIsNone(report["pinned_cpus"])
        self.assertIsNotNone(report["server_cpu_s"])
        self.assertGreaterEqual(report["server_cpu_s"], 0.0)
        self.assertIsNotNone(report["server_cpu_us_per_frame"])
        self.assertEqual([p["robot_id"] for p in report["per_robot"]], ["load-0", "load-1"])
        self.assertTrue(all(p["closed"] and p["status"] == "OK" for p in report["per_robot"]), report["per_robot"])
        self.assertIn("s: sent", r.stderr, "progress once per second on stderr")

    def test_batches_pinning_and_no_server_pid(self):
        with EchoServer(BIN_DIR) as echo:
            r = run_load("--server", echo.address, "--robots", "1", "--rate-hz", "500", "--seconds", "1",
                         "--batch", "7", "--cpus", "0", "--json", str(self.out))
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads(self.out.read_text())
        self.assertEqual(report["frames_sent"], 500)  # 71 batches of 7 and one of 3
        self.assertEqual(report["verdicts"], 500)
        self.assertEqual(report["sequence_errors"], 0)
        self.assertEqual(report["pinned_cpus"], [0])
        self.assertIsNone(report["server_cpu_s"])
        self.assertIsNone(report["server_cpu_us_per_frame"])

    def test_an_unreachable_server_is_a_clear_error(self):
        address = f"127.0.0.1:{closed_port()}"
        r = run_load("--server", address, "--robots", "2", "--seconds", "1", "--json", str(self.out), timeout=30)
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertIn(f"server {address}", r.stderr)
        self.assertIn("UNAVAILABLE", r.stderr)
        self.assertFalse(self.out.exists())

    def test_a_batch_above_the_servers_limit_is_refused(self):
        with EchoServer(BIN_DIR) as echo:
            r = run_load("--server", echo.address, "--batch", "300", "--seconds", "1", "--json", str(self.out))
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertIn("batch 300 exceeds the server's limit of 256", r.stderr)

    def test_help_says_how_many_threads(self):
        r = run_load("--help")
        self.assertEqual(r.returncode, 0)
        self.assertIn("Threads: 3 whatever K", r.stdout)


if __name__ == "__main__":
    os.environ.setdefault("TMPDIR", tempfile.gettempdir())
    unittest.main(verbosity=2)
