#!/usr/bin/env python3
"""Instruction counts per source line of neumann's own code, inlining folded in.

callgrind_annotate charges an inlined instruction to the innermost source line, which for
Rust is mostly a line of core, glam or wide; this script charges it instead to the innermost
line of neumann's own `src/` or `kernels/src/`, which is the line one would change.

    RUSTFLAGS="-C target-cpu=x86-64-v3" CARGO_TARGET_DIR=/tmp/v3 cargo build --release
    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=cg.out \\
        /tmp/v3/release/neumann render scenes/cornell.toml --method bdpt --backend packet \\
        --spp 8 --width 128 --height 96 --threads 1 --hdr /tmp/x.exr -q
    python3 benches/cg_lines.py cg.out /tmp/v3/release/neumann [FUNCTION] [N]

FUNCTION (a substring of the callgrind function name, e.g. trace_camera) restricts the
count to that function's own instructions; N lines are printed (default 40). Needs
addr2line (binutils). valgrind does not decode AVX-512, hence the x86-64-v3 build.
"""
import collections
import re
import subprocess
import sys


def main():
    path, binary = sys.argv[1], sys.argv[2]
    want = sys.argv[3] if len(sys.argv) > 3 else ""
    top = int(sys.argv[4]) if len(sys.argv) > 4 else 40
    names = {}

    def name(kind, text):
        m = re.match(r"\((\d+)\)(?: (.*))?", text)
        if not m:
            return text
        key = (kind, m.group(1))
        if m.group(2):
            names[key] = m.group(2)
        return names.get(key, "?")

    kinds = {"ob": "ob", "cob": "ob", "fl": "fl", "fi": "fl", "fe": "fl", "cfi": "fl",
             "cfl": "fl", "fn": "fn", "cfn": "fn"}
    ob = fn = None
    addr = 0
    after_call = False
    cost = collections.Counter()
    for raw in open(path):
        raw = raw.rstrip("\n")
        key, eq, rest = raw.partition("=")
        if eq and key in kinds:
            n = name(kinds[key], rest)
            if key == "ob":
                ob = n
            elif key == "fn":
                fn = n
            continue
        if raw.startswith("calls="):
            after_call = True  # the next cost line is the callee's, not this function's
            continue
        if not raw or raw[0] not in "+-*0123456789":
            continue
        parts = raw.split()
        if len(parts) < 3:
            continue
        a = parts[0]
        if a.startswith("0x"):
            addr = int(a, 16)
        elif a.startswith("+"):
            addr += int(a[1:], 0)
        elif a.startswith("-"):
            addr -= int(a[1:], 0)
        if after_call:
            after_call = False
            continue
        if ob and binary in ob and fn and want in fn:
            cost[addr] += int(parts[2])
    addrs = [a for a, c in cost.items() if c > 0]
    out = subprocess.run(["addr2line", "-i", "-a", "-e", binary] + [hex(a) for a in addrs],
                         capture_output=True, text=True, check=True).stdout.split("\n")
    chains, cur = {}, None
    for line in out:
        if line.startswith("0x"):
            cur = int(line, 16)
            chains[cur] = []
        elif line and cur is not None:
            chains[cur].append(line)
    lines = collections.Counter()
    for a in addrs:
        where = "?"
        for frame in chains.get(a, []):
            m = re.search(r"((?:kernels/)?src/\S+)", frame)
            if m and "/rustc/" not in frame and "/.cargo/" not in frame:
                where = m.group(1)
                break
        lines[where] += cost[a]
    total = sum(cost.values())
    print(f"total {total:,}")
    for where, c in lines.most_common(top):
        print(f"{c:>13,} {100 * c / max(total, 1):5.1f}% {where}")


if __name__ == "__main__":
    main()
