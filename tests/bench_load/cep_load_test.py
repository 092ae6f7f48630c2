"""cep-load against cep-echo-server and cep-server over loopback: the JSON's counts, fields
and percentiles; the clear errors for an unreachable server, a batch above the server's limit
and an open the server refuses.

Usage: cep_load_test.py BIN_DIR [unittest args]
"""
import json
import pathlib
import subprocess
import sys
import tempfile
import unittest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from servers import classifier_server, closed_port, echo_server, make_registry  # noqa: E402

BIN_DIR = pathlib.Path(sys.argv.pop(1) if len(sys.argv) > 1 else "build/bin")
FIELDS = ["robots", "rate_hz", "seconds", "batch", "frames_sent", "verdicts", "dropped", "late_frames", "errors",
          "p50_us", "p99_us", "p999_us", "max_us", "server_cpu_s", "server_cpu_us_per_frame", "client_threads",
          "pinned_cpus"]


def run_load(*args, timeout=60):
    return subprocess.run([str(BIN_DIR / "cep-load"), *args], capture_output=True, text=True, timeout=timeout)


class LoadTestCase(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory(prefix="cep_load_test_")
        self.folder = pathlib.Path(self.dir.name)
        self.out = self.folder / "out.json"

    def tearDown(self):
        self.dir.cleanup()

    def check_clean_run(self, report, expected_frames):
        for field in FIELDS:
            self.assertIn(field, report)
        self.assertLessEqual(abs(report["frames_sent"] - expected_frames), 0.1 * expected_frames, report)
        self.assertEqual(report["verdicts"], report["frames_sent"])
        self.assertEqual(report["dropped"], 0)
        self.assertEqual(report["errors"], 0)
        self.assertTrue(0 < report["p50_us"] <= report["p99_us"] <= report["p999_us"] <= report["max_us"], report)
        self.assertTrue(all(p["closed"] and p["status"] == "OK" for p in report["per_robot"]), report["per_robot"])


class AgainstEcho(LoadTestCase):
    def test_two_robots_at_200_hz(self):
        with echo_server(BIN_DIR, self.folder / "echo.log") as echo:
            r = run_load("--server", echo.address, "--robots", "2", "--rate-hz", "200", "--seconds", "2",
                         "--server-pid", str(echo.pid), "--json", str(self.out))
            self.assertEqual(echo.stop(), 0, "the echo server exits cleanly on SIGTERM")
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads(self.out.read_text())
        self.check_clean_run(report, 2 * 200 * 2)
        self.assertEqual((report["robots"], report["rate_hz"], report["seconds"], report["batch"]), (2, 200, 2, 1))
        self.assertEqual(report["client_threads"], 3)
        self.assertIsNone(report["pinned_cpus"])
        self.assertIsNotNone(report["server_cpu_s"])
        self.assertGreaterEqual(report["server_cpu_s"], 0.0)
        self.assertIsNotNone(report["server_cpu_us_per_frame"])
        self.assertEqual([p["robot_id"] for p in report["per_robot"]], ["load-0", "load-1"])
        self.assertIn("s: sent", r.stderr, "progress once per second on stderr")

    def test_batches_pinning_and_no_server_pid(self):
        with echo_server(BIN_DIR, self.folder / "echo.log") as echo:
            r = run_load("--server", echo.address, "--robots", "3", "--rate-hz", "500", "--seconds", "1",
                         "--batch", "7", "--cpus", "0", "--json", str(self.out))
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads(self.out.read_text())
        self.assertEqual(report["frames_sent"], 3 * 500)  # per robot 71 batches of 7 and one of 3
        self.assertEqual(report["verdicts"], 3 * 500)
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
        with echo_server(BIN_DIR, self.folder / "echo.log") as echo:
            r = run_load("--server", echo.address, "--batch", "300", "--seconds", "1", "--json", str(self.out))
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertIn("batch 300 exceeds the server's limit of 256", r.stderr)

    def test_help_says_how_many_threads(self):
        r = run_load("--help")
        self.assertEqual(r.returncode, 0)
        self.assertIn("Threads: 3 whatever K", r.stdout)


class AgainstCepServer(LoadTestCase):
    """The real server with a 500 Hz TBM model trained on the bundled samples."""

    @classmethod
    def setUpClass(cls):
        cls.registry_dir = tempfile.TemporaryDirectory(prefix="cep_load_registry_")
        cls.registry = make_registry(BIN_DIR, ROOT, cls.registry_dir.name)

    @classmethod
    def tearDownClass(cls):
        cls.registry_dir.cleanup()

    def test_two_robots_get_a_verdict_for_every_frame(self):
        with classifier_server(BIN_DIR, self.registry, self.folder / "server.log") as server:
            r = run_load("--server", server.address, "--robots", "2", "--rate-hz", "200", "--stream-rate-hz", "500",
                         "--seconds", "2", "--batch", "2", "--server-pid", str(server.pid), "--json", str(self.out))
            self.assertEqual(server.stop(), 0)
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads(self.out.read_text())
        self.check_clean_run(report, 2 * 200 * 2)
        self.assertEqual(report["stream_rate_hz"], 500)
        self.assertEqual(report["verdict_errors"], 0)
        self.assertEqual(report["sequence_errors"], 0)
        self.assertIsNotNone(report["server_cpu_us_per_frame"])

    def test_an_open_the_server_refuses_names_the_status(self):
        with classifier_server(BIN_DIR, self.registry, self.folder / "server.log") as server:
            # The model runs at 500 Hz; a stream declaring 1000 Hz is refused at open.
            r = run_load("--server", server.address, "--rate-hz", "1000", "--seconds", "1", "--json", str(self.out))
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertIn(f"server {server.address}: stream load-0: open failed: INVALID_ARGUMENT: ", r.stderr)
        self.assertIn("500", r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
