#!/usr/bin/env python3
"""Tests of the source checks in tools/checks/: each must flag what it exists to flag."""
import pathlib
import shutil
import subprocess
import sys
import tempfile
import unittest

CHECKS = pathlib.Path(__file__).resolve().parents[2] / "tools" / "checks"


def run(script, *args):
    return subprocess.run([sys.executable, str(CHECKS / script), *map(str, args)], capture_output=True, text=True)


class CorePurity(unittest.TestCase):
    def setUp(self):
        self.dir = pathlib.Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, self.dir)
        (self.dir / "src").mkdir()
        self.allow = self.dir / "allow.txt"
        self.allow.write_text("")

    def test_flags_io_threads_clocks_rand_and_logging(self):
        (self.dir / "src" / "bad.cpp").write_text(
            '#include <fstream>\n#include <thread>\n#include <chrono>\nint f() { return std::rand(); }\n'
            'void g() { spdlog::info("x"); }\n')
        r = run("core_purity.py", self.dir, self.allow)
        self.assertEqual(r.returncode, 1, r.stdout)
        for name in ("fstream", "thread", "chrono", "rand", "spdlog"):
            self.assertIn(f": {name}: ", r.stdout)
        self.assertIn("bad.cpp:4:", r.stdout)

    def test_ignores_comments_and_strings_and_honours_the_allow_list(self):
        (self.dir / "src" / "ok.cpp").write_text(
            '// std::rand() and <fstream> in a comment\nconst char* s = "spdlog std::chrono";\nint h() { return operand(1); }\n'
            'void k() { std::srand(1); }\n')
        self.allow.write_text("src/ok.cpp rand  # the one exception\n")
        r = run("core_purity.py", self.dir, self.allow)
        self.assertEqual(r.returncode, 0, r.stdout)

    def test_a_stale_allow_list_line_fails(self):
        (self.dir / "src" / "ok.cpp").write_text("int x = 1;\n")
        self.allow.write_text("src/ok.cpp rand  # nothing left to excuse\n")
        r = run("core_purity.py", self.dir, self.allow)
        self.assertEqual(r.returncode, 1)
        self.assertIn("matches nothing", r.stdout)


class FunctionLengths(unittest.TestCase):
    def test_measures_bodies_and_fails_above_the_limit(self):
        d = pathlib.Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, d)
        body = "\n".join(f"  x += {i};" for i in range(10))
        (d / "a.cpp").write_text(
            "namespace n {\nint shortOne(int x) {\n  return x;\n}\n"
            f"int longOne(int x) {{\n  auto l = [&]() {{ return '}}'; }};\n{body}\n  return x;\n}}\n"
            "struct S {\n  S() : v(1) {\n    v = 2;\n  }\n  int v;\n};\n}\n")
        r = run("function_lengths.py", "--max", "14", "--top", "5", d)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        rows = [line.split() for line in r.stdout.splitlines()]
        # The lambda and the '}' in its character literal stay inside longOne.
        self.assertEqual([(row[0], row[2]) for row in rows], [("14", "longOne"), ("3", "S"), ("3", "shortOne")], r.stdout)
        r = run("function_lengths.py", "--max", "13", d)
        self.assertEqual(r.returncode, 1)
        self.assertIn("1 function(s) longer than 13 lines", r.stderr)


if __name__ == "__main__":
    unittest.main()
