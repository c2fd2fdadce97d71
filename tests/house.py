#!/usr/bin/env python3
"""The workspace's shape, as figures: crates (floors) and their arrows, each crate's share of
the code, modules (rooms), import circles between modules of one crate, and non-test functions
over 80 lines.

    python3 tests/house.py            the figures
    python3 tests/house.py --check    also exit 1 when a rule of ARCHITECTURE.md is broken:
                                      an import circle, a crate over 35 % of the code, a
                                      non-test function over 80 lines that is not a numeric
                                      kernel

Code counts non-blank lines of src/ (tests/ and benches/ are left out; a `#[cfg(test)] mod`
inside src/ is counted as test code and left out too, and so is the file of a
`#[cfg(test)] mod name;` declared without a body). Functions are found by their `fn`
line and matching braces; a numeric kernel may be long when its comment says why: the comment
block right above its `fn` line contains "numeric kernel" and the reason.
"""
import json
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LONG = 80


def metadata():
    out = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def strip_tests(lines):
    """The lines outside `#[cfg(test)] mod ... { }` blocks, each as (number, text)."""
    kept, i = [], 0
    while i < len(lines):
        # Other attributes may stand between `#[cfg(test)]` and the `mod` line.
        j = i + 1
        while j < len(lines) and lines[i].strip() == "#[cfg(test)]" and lines[j].strip().startswith("#["):
            j += 1
        if lines[i].strip() == "#[cfg(test)]" and j < len(lines) and re.match(r"\s*(pub )?mod \w+ \{", lines[j]):
            depth, i = 0, j
            while i < len(lines):
                depth += lines[i].count("{") - lines[i].count("}")
                i += 1
                if depth <= 0:
                    break
            continue
        kept.append((i + 1, lines[i]))
        i += 1
    return kept


FN = re.compile(r"^\s*(pub(\([^)]*\))? )?(const )?(async )?(unsafe )?fn (\w+)")


def is_kernel(kept, idx):
    """Whether the comment and attribute lines right above line `idx` call it a numeric kernel."""
    j = idx - 1
    while j >= 0 and kept[j][1].strip().startswith(("//", "#[")):
        if "numeric kernel" in kept[j][1]:
            return True
        j -= 1
    return False


def long_functions(path, kept):
    found = []
    for idx, (n, text) in enumerate(kept):
        m = FN.match(text)
        if not m:
            continue
        depth, started = 0, False
        for n2, t2 in kept[idx:]:
            code = re.sub(r"//.*", "", t2)
            code = re.sub(r"'[^'\\]'|'\\.'", "", code)
            code = re.sub(r'"([^"\\]|\\.)*"', "", code)
            # A `;` outside brackets and parentheses (not the one of `[T; N]`) before any
            # `{` ends a declaration without a body.
            bare = code
            while True:
                b = re.sub(r"\[[^\[\]]*\]|\([^()]*\)", "", bare)
                if b == bare:
                    break
                bare = b
            if ";" in bare and not started and "{" not in code:
                break
            depth += code.count("{") - code.count("}")
            started = started or "{" in code
            if started and depth <= 0:
                if n2 - n + 1 > LONG:
                    found.append((n2 - n + 1, f"{path.relative_to(ROOT)}:{n} {m.group(6)}",
                                  is_kernel(kept, idx)))
                break
    return found


def test_module_files(files):
    """The files of the modules declared `#[cfg(test)] mod name;` (no body) in `files`: test
    code in a file of its own, `name.rs` or `name/mod.rs` beside the declaring module's own
    directory."""
    found = set()
    for f in files:
        lines = f.read_text().splitlines()
        for i, line in enumerate(lines):
            if line.strip() != "#[cfg(test)]":
                continue
            j = i + 1
            while j < len(lines) and lines[j].strip().startswith("#["):
                j += 1
            m = j < len(lines) and re.match(r"\s*(pub(\([^)]*\))? )?mod (\w+);", lines[j])
            if not m:
                continue
            here = f.parent if f.stem in ("mod", "lib", "main") else f.parent / f.stem
            found.update(c for c in (here / f"{m.group(3)}.rs", here / m.group(3) / "mod.rs")
                         if c.exists())
    return found


def module_of(src, path):
    rel = path.relative_to(src).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return "::".join(parts) or "crate"


def circles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def main():
    check = "--check" in sys.argv[1:]
    meta = metadata()
    members = {p["name"]: p for p in meta["packages"]}
    arrows = sorted((n, d["name"]) for n, p in members.items()
                    for d in p["dependencies"] if d["name"] in members and d.get("kind") is None)
    lines, rooms, longs, circ = {}, {}, [], []
    for name, p in members.items():
        src = Path(p["manifest_path"]).parent / "src"
        total, graph = 0, defaultdict(set)
        files = sorted(f for f in src.rglob("*.rs") if "bin" not in f.relative_to(src).parts)
        tests = test_module_files(files)
        files = [f for f in files if f not in tests]
        for f in files:
            kept = strip_tests(f.read_text().splitlines())
            total += sum(1 for _, t in kept if t.strip())
            longs += long_functions(f, kept)
            mod = module_of(src, f)
            top = mod.split("::")[0]
            for _, line in kept:
                t = re.sub(r"//.*", "", line)  # doc links are not imports
                for m in re.finditer(r"\bcrate::(\w+)", t):
                    other = m.group(1)
                    is_module = (src / f"{other}.rs").exists() or (src / other).is_dir()
                    if other != top and is_module:
                        graph[top].add(other)
                if "::" in mod:
                    for m in re.finditer(r"\bsuper::(\w+)", t):
                        parent = mod.split("::")[:-1]
                        sib = "::".join(parent + [m.group(1)])
                        if sib != mod and ((src.joinpath(*parent, m.group(1) + ".rs")).exists()):
                            graph[mod].add(sib)
        lines[name] = total
        rooms[name] = len(files)
        circ += [(name, c) for c in circles(graph)]
    all_lines = sum(lines.values())
    print(f"floors (crates): {len(members)}; rooms (modules): {sum(rooms.values())}; arrows: {len(arrows)}; "
          f"import circles: {len(circ)}; functions over {LONG} lines: {len(longs)}")
    print(f"{'crate':16} {'lines':>7} {'share':>6} {'modules':>7}")
    for name in sorted(lines, key=lambda n: -lines[n]):
        print(f"{name:16} {lines[name]:7d} {100 * lines[name] / all_lines:5.1f}% {rooms[name]:7d}")
    print("arrows: " + ", ".join(f"{a} -> {b}" for a, b in arrows))
    for name, c in circ:
        print(f"import circle in {name}: {' <-> '.join(c)}")
    for n, where, kernel in sorted(longs, reverse=True):
        print(f"long function: {n:4d} lines  {where}{'  (numeric kernel)' if kernel else ''}")
    if check:
        bad = [f"{n} holds {100 * lines[n] / all_lines:.1f} % of the code (more than 35 %)"
               for n in lines if lines[n] > 0.35 * all_lines]
        bad += [f"import circle in {n}: {' <-> '.join(c)}" for n, c in circ]
        bad += [f"{where} is {n} lines (more than {LONG}) and not a numeric kernel"
                for n, where, kernel in longs if not kernel]
        for b in bad:
            print(f"house.py: {b}", file=sys.stderr)
        sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
