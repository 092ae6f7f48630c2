#!/usr/bin/env python3
"""Lists C++ function bodies by length (lines from the opening to the closing brace).

Usage: function_lengths.py [--max N] [--top K] PATH...
A lexical scan (comments, strings, character and raw-string literals skipped): a brace that
opens at namespace or class scope after a `)` (possibly followed by const, noexcept, override,
a trailing return type or a constructor's initialiser list) is a function body. Lambdas and
local classes count toward the function that holds them. With --max, exits 1 when a body is
longer than N lines and names it.
"""
import argparse
import pathlib
import re
import sys

from cpp_lexer import strip


HEAD = re.compile(r"(\)|\bconst|\bnoexcept|\boverride|\bfinal|\bmutable)\s*$")


def functions(path):
    text = strip(path.read_text(encoding="utf-8", errors="replace"))
    stack = []  # entries: ("scope"|"function"|"other", start index)
    found = []
    for i, c in enumerate(text):
        if c == "{":
            inside_function = any(kind == "function" for kind, _ in stack)
            kind = "other"
            if not inside_function:
                before = text[max(0, i - 400):i]
                # Strip a constructor initialiser list or trailing return type back to the ')'.
                head = before.rstrip()
                if re.search(r"\b(namespace|class|struct|union|enum)\b[^;{}()]*$", head):
                    kind = "scope"
                elif HEAD.search(head) or re.search(r"\)\s*(->[^;{}]*|:[^;{}]*)$", head):
                    kind = "function"
                elif re.search(r'extern\s*$', head):
                    kind = "scope"
            stack.append((kind, i))
        elif c == "}" and stack:
            kind, start = stack.pop()
            if kind == "function":
                line0 = text.count("\n", 0, start) + 1
                line1 = text.count("\n", 0, i) + 1
                # The signature runs from the previous ';', '{' or '}' to the body; the function's
                # name is the first identifier there that a '(' follows (not an initialiser's).
                sig = re.split(r"[;{}]", text[max(0, start - 600):start])[-1]
                name = re.search(r"([~\w:]+)\s*\(", sig)
                found.append((line1 - line0 + 1, str(path), line0, name.group(1) if name else "?"))
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max", type=int)
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("paths", nargs="+")
    args = ap.parse_args()
    files = []
    for p in map(pathlib.Path, args.paths):
        files += sorted(p.rglob("*.cpp")) + sorted(p.rglob("*.hpp")) if p.is_dir() else [p]
    found = sorted((f for path in files for f in functions(path)), reverse=True)
    for length, path, line, name in found[: args.top]:
        print(f"{length:5d}  {path}:{line}  {name}")
    if args.max is not None:
        over = [f for f in found if f[0] > args.max]
        if over:
            print(f"function_lengths: {len(over)} function(s) longer than {args.max} lines", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
