#!/usr/bin/env python3
"""Fails when cep::core touches the file system, threads, clocks, the global random state or
logging (STYLE.md: a pure core, I/O at the edges).

Usage: core_purity.py CORE_DIR ALLOW_LIST
Scans every .hpp/.cpp under CORE_DIR with comments and string literals removed for the
patterns below. A hit is allowed only when ALLOW_LIST has a line `<path relative to CORE_DIR>
<pattern name>  # reason` for it; an allow-list line that matches nothing fails too, so the
list never outlives the code it excuses.
"""
import pathlib
import re
import sys

from cpp_lexer import strip

PATTERNS = {
    "fstream": re.compile(r"#\s*include\s*<fstream>"),
    "posix_io": re.compile(r"#\s*include\s*<(fcntl\.h|unistd\.h|sys/stat\.h|dirent\.h)>|::(open|write|fsync|rename|unlink)\s*\("),
    "filesystem": re.compile(r"#\s*include\s*<filesystem>|\bstd::filesystem\b"),
    "thread": re.compile(r"#\s*include\s*<(thread|mutex|shared_mutex|condition_variable|future)>|\bstd::(thread|jthread|mutex)\b"),
    "chrono": re.compile(r"#\s*include\s*<(chrono|ctime)>|\bstd::chrono\b"),
    "rand": re.compile(r"\bstd::s?rand\b|(?<![\w:.>])s?rand\s*\("),
    "spdlog": re.compile(r"\bspdlog\b"),
    "stdio": re.compile(r"#\s*include\s*<(iostream|cstdio)>|\bstd::(cout|cerr|clog)\b|\b(printf|fopen)\s*\("),
}


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    core = pathlib.Path(sys.argv[1])
    allowed = {}
    for number, line in enumerate(pathlib.Path(sys.argv[2]).read_text().splitlines(), 1):
        body = line.split("#", 1)[0].split()
        if not body:
            continue
        if len(body) != 2 or body[1] not in PATTERNS or "#" not in line:
            print(f"{sys.argv[2]}:{number}: expected '<path> <pattern>  # reason', pattern one of {sorted(PATTERNS)}")
            return 2
        allowed[(body[0], body[1])] = False
    hits = 0
    for path in sorted(list(core.rglob("*.hpp")) + list(core.rglob("*.cpp"))):
        rel = path.relative_to(core).as_posix()
        code = strip(path.read_text(encoding="utf-8"), keep_preprocessor=True)
        for name, pattern in PATTERNS.items():
            for m in pattern.finditer(code):
                if (rel, name) in allowed:
                    allowed[(rel, name)] = True
                    continue
                line = code.count("\n", 0, m.start()) + 1
                print(f"{core / rel}:{line}: {name}: '{m.group(0).strip()}' has no place in cep::core (I/O, threads, "
                      f"clocks and logging live at the edges; see {sys.argv[2]})")
                hits += 1
    for (rel, name), used in allowed.items():
        if not used:
            print(f"{sys.argv[2]}: '{rel} {name}' matches nothing: remove it")
            hits += 1
    if hits == 0:
        print(f"core_purity: {core} is clean")
    return 1 if hits else 0


if __name__ == "__main__":
    sys.exit(main())
