#!/usr/bin/env python3
"""Fails when a component includes the headers of a component it may not depend on, so the
drawing of the imports (docs/architecture.md) keeps running one way.

Usage: layers.py SOURCE_ROOT
"""
import pathlib
import re
import sys

# Each component (top-level folder) and the components whose headers it may include.
ALLOWED = {
    "core": {"core"},
    "analysis": {"analysis", "core"},
    "io": {"io", "core"},
    "registry": {"registry", "core"},
    "sim": {"sim", "io", "core"},
    "trainer": {"trainer", "registry", "analysis", "io", "core", "proto"},
    "client": {"client", "analysis", "io", "core"},
}
INCLUDE = re.compile(r'^\s*#\s*include\s*"cep/([a-z0-9_]+)/', re.M)
# Include folders that are not named after their component: the generated gRPC code.
FOLDER_OF = {"v1": "proto"}


def main():
    root = pathlib.Path(sys.argv[1])
    bad = 0
    for component, allowed in ALLOWED.items():
        for path in sorted((root / component).rglob("*.[ch]pp")):
            for m in INCLUDE.finditer(path.read_text(encoding="utf-8")):
                if FOLDER_OF.get(m.group(1), m.group(1)) not in allowed:
                    line = path.read_text(encoding="utf-8").count("\n", 0, m.start()) + 1
                    print(f"{path}:{line}: {component} includes cep/{m.group(1)}/, but may use only {sorted(allowed)}")
                    bad += 1
    if bad == 0:
        print("layers: every include runs the allowed way")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
