#!/usr/bin/env python3
"""Fails when a component includes the headers of a component it may not depend on, so the
drawing of the imports (docs/architecture.md) keeps running one way.

Usage: layers.py SOURCE_ROOT
"""
import pathlib
import re
import sys

# Each part of the tree (a folder, or one file) and the components whose headers it may include;
# a file follows the longest entry that contains it.
ALLOWED = {
    "core": {"core"},
    "analysis": {"analysis", "core"},
    "io": {"io", "core"},
    "registry": {"registry", "core"},
    # cep::rpc, the service edge of every gRPC server: statuses, tokens, TLS; no generated code.
    "rpc": {"rpc", "registry", "core"},
    "sim": {"sim", "io", "core"},
    # cep::trainer neither opens files nor speaks gRPC: the CLI opens files, the service speaks gRPC.
    "trainer": {"trainer", "registry", "analysis", "core"},
    # cep::trainer_service: the trainer's gRPC services and their stand-alone host.
    "trainer/include/cep/trainer/trainer_service.hpp": {"trainer", "registry", "analysis", "core", "rpc"},
    "trainer/src/trainer_service.cpp": {"trainer", "registry", "analysis", "core", "rpc", "proto"},
    "trainer/src/trainer_services.cpp": {"trainer", "registry", "analysis", "core", "rpc", "proto"},
    "trainer/src/service_messages.hpp": {"trainer", "registry", "core", "proto"},
    "trainer/src/service_messages.cpp": {"trainer", "registry", "core", "proto"},
    "trainer/cli": {"trainer", "registry", "analysis", "io", "core", "rpc"},
    "client": {"client", "analysis", "io", "core"},
    # The operator's commands of `cep`: gRPC clients of cep-server.
    "client/cli/operator.cpp": {"client", "core", "rpc", "proto"},
    # cep::robotd, the robot-side daemon: a robot behind cep::RobotInterface, its stream to
    # cep-server; no simulator (a real arm's adapter needs none). Its CLI adds the twin.
    "client/robotd": {"robotd", "rpc", "core", "proto"},
    "client/robotd/include": {"robotd", "rpc", "core"},
    "client/robotd/cli": {"robotd", "rpc", "sim", "io", "core"},
    # cep::server, the classifier server: hosts the Monitor and the trainer's services; its
    # public headers stay free of generated code.
    "server": {"server", "trainer", "registry", "rpc", "core", "proto"},
    "server/include": {"server", "trainer", "registry", "rpc", "core"},
}
INCLUDE = re.compile(r'^\s*#\s*include\s*"cep/([a-z0-9_]+)/', re.M)
# Include folders that are not named after their component: the generated gRPC code.
FOLDER_OF = {"v1": "proto"}


def rule_for(rel):
    best = None
    for part in ALLOWED:
        if rel == part or rel.startswith(part + "/"):
            if best is None or len(part) > len(best):
                best = part
    return best


def main():
    root = pathlib.Path(sys.argv[1])
    bad = 0
    for path in sorted(root.rglob("*.[ch]pp")):
        rel = path.relative_to(root).as_posix()
        part = rule_for(rel)
        if part is None:
            continue
        text = path.read_text(encoding="utf-8")
        for m in INCLUDE.finditer(text):
            if FOLDER_OF.get(m.group(1), m.group(1)) not in ALLOWED[part]:
                line = text.count("\n", 0, m.start()) + 1
                print(f"{path}:{line}: {part} includes cep/{m.group(1)}/, but may use only {sorted(ALLOWED[part])}")
                bad += 1
    if bad == 0:
        print("layers: every include runs the allowed way")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
