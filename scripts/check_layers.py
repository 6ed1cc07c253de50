#!/usr/bin/env python3
"""Checks the workspace's layering (ARCHITECTURE.md, "Layers"):

1. Folders: a crate uses only crates of its own folder or of a lower one, in the order
   mjcf/ < assets/ < retarget/ < envs/ < sdk/ < tests/, examples/.
2. Files: within each crate, the files' references to each other (`use crate::...`,
   `crate::a::b` in code, `super::`, re-exports of `lib.rs`/`mod.rs` followed to the file
   that defines the item) form no cycle, and no file refers to a file of a folder above it
   (its crate's `lib.rs`, or the `mod.rs` of a module it lives in) except through such a
   re-export followed down.

Prints every violation and exits 1 if there is any. Run: python3 scripts/check_layers.py
"""

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ["mjcf", "assets", "retarget", "envs", "sdk", "tests", "examples"]
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def layer_of(manifest: Path) -> int:
    top = manifest.relative_to(ROOT).parts[0]
    if top not in LAYERS:
        raise SystemExit(f"{manifest}: crate outside the layered folders")
    # tests/ and examples/ are both the top: either may use every crate.
    return min(LAYERS.index(top), LAYERS.index("tests"))


def crates():
    meta = json.loads(
        subprocess.check_output(
            ["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
            cwd=ROOT,
        )
    )
    return meta["packages"]


def check_folders(packages) -> list[str]:
    by_name = {p["name"]: Path(p["manifest_path"]) for p in packages}
    bad = []
    for p in packages:
        mine = Path(p["manifest_path"])
        for d in p["dependencies"]:
            if d["name"] in by_name and d["kind"] != "dev":
                theirs = by_name[d["name"]]
                if layer_of(theirs) > layer_of(mine):
                    bad.append(
                        f"{mine.parent.relative_to(ROOT)} ({p['name']}) uses "
                        f"{theirs.parent.relative_to(ROOT)} ({d['name']}), a higher folder"
                    )
    return bad


def strip(src: str) -> str:
    """The code without comments and string literals (doc links are not imports)."""
    src = re.sub(r"/\*.*?\*/", "", src, flags=re.S)
    src = re.sub(r"//[^\n]*", "", src)
    src = re.sub(r'r#*"(?:.|\n)*?"#*', '""', src)
    src = re.sub(r'"(?:\\.|[^"\\])*"', '""', src)
    # In an inline module (`mod tests { ... }`), `super::` is the file itself.
    out, i = [], 0
    for m in re.finditer(rf"\bmod\s+{IDENT}\s*\{{", src):
        if m.start() < i:
            continue
        depth, j = 1, m.end()
        while j < len(src) and depth:
            depth += {"{": 1, "}": -1}.get(src[j], 0)
            j += 1
        out.append(src[i : m.end()])
        out.append(src[m.end() : j].replace("super::", "self::"))
        i = j
    out.append(src[i:])
    return "".join(out)


def module_files(src_root: Path) -> dict[tuple, Path]:
    """Module path (a tuple of names) -> its file, for every .rs file under src/."""
    mods = {}
    for f in src_root.rglob("*.rs"):
        rel = f.relative_to(src_root).with_suffix("").parts
        if rel == ("lib",) or rel == ("main",):
            path = ()
        elif rel[-1] == "mod":
            path = rel[:-1]
        else:
            path = rel
        mods[path] = f
    return mods


def use_paths(code: str):
    """Every `crate::`/`super::`/`self::` path in the code, grouped imports expanded."""
    out = []
    for m in re.finditer(r"\buse\s+([^;]+);", code):
        out.extend(expand(tidy(m.group(1))))
    for m in re.finditer(rf"\b((?:crate|super|self)(?:::{IDENT})+)", code):
        out.append(m.group(1).split("::"))
    return [p for p in out if p and p[0] in ("crate", "super", "self")] + [
        ["self"] + p for p in out if p and p[0] not in ("crate", "super", "self")
    ]


def expand(tree: str) -> list[list[str]]:
    """`a::{b, c::{d, e as f}}` -> [[a, b], [a, c, d], [a, c, e]] (aliases dropped)."""
    i = tree.find("{")
    if i < 0:
        return [tree.split(" as ")[0].strip().split("::")]
    head = [s for s in tree[:i].split("::") if s]
    body = tree[i + 1 : tree.rfind("}")]
    parts, depth, cur = [], 0, ""
    for ch in body:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    parts.append(cur)
    out = []
    for p in parts:
        if p.strip():
            out.extend(head + e for e in expand(p.strip()))
    return out


def tidy(tree: str) -> str:
    """A use tree on one line, with no spaces around `::`, braces and commas."""
    tree = re.sub(r"\s+", " ", tree)
    return re.sub(r"\s*(::|\{|\}|,)\s*", r"\1", tree).strip()


def reexports(code: str, here: tuple, children) -> dict[str, tuple]:
    """Names a lib.rs/mod.rs re-exports (`pub use x::Y;`) -> the absolute path they name."""
    names = {}
    for m in re.finditer(r"\bpub\s+use\s+([^;]+);", code):
        for p in expand(tidy(m.group(1))):
            if p and p[-1] == "*":
                absolute = resolve_rel(p[:-1], here)
                if absolute is not None:
                    names.setdefault("*", []).append(absolute)
                continue
            if not p or p[-1] == "self":
                continue
            name = p[-1]
            if p[0] not in ("crate", "self", "super") and not children(here, p[0]):
                names[name] = None  # another crate's item: no edge inside this one
                continue
            absolute = resolve_rel(p, here)
            if absolute is not None:
                names[name] = absolute
    return names


def resolve_rel(p: list[str], here: tuple):
    if p[0] == "crate":
        return tuple(p[1:])
    if p[0] == "self":
        return here + tuple(p[1:])
    if p[0] == "super":
        base = list(here)
        while p and p[0] == "super":
            if not base:
                return None
            base.pop()
            p = p[1:]
        return tuple(base) + tuple(p)
    # A bare path in a re-export is relative to the module (`pub use env::Env`).
    return here + tuple(p)


def check_files(crate_dir: Path, name: str) -> list[str]:
    src_root = crate_dir / "src"
    if not src_root.is_dir():
        return []
    mods = module_files(src_root)
    codes = {path: strip(f.read_text()) for path, f in mods.items()}
    def children(here, name):
        return here + (name,) in mods

    exported = {path: reexports(codes[path], path, children) for path in mods}

    def target(absolute: tuple):
        """The file defining the item at `absolute`, following re-exports down."""
        for _ in range(8):
            k = len(absolute)
            while k > 0 and absolute[:k] not in mods:
                k -= 1
            module = absolute[:k]
            rest = absolute[k:]
            globbed = [
                g
                for g in exported.get(module, {}).get("*", [])
                if g in codes
                and re.search(rf"\b(fn|struct|enum|const|static|type|trait)\s+{rest[0]}\b", codes[g])
            ] if rest else []
            if rest and rest[0] not in exported.get(module, {}) and globbed:
                absolute = globbed[0] + rest
                continue
            if rest and rest[0] in exported.get(module, {}):
                if exported[module][rest[0]] is None:
                    return None
                nxt = exported[module][rest[0]] + rest[1:]
                if nxt == absolute:
                    return module
                absolute = nxt
                continue
            return module
        return absolute

    edges = {}
    for path in mods:
        here = path
        # A file's own module path; `super` in a non-mod.rs file counts from its parent.
        children = {m[-1] for m in mods if len(m) == len(here) + 1 and m[: len(here)] == here}
        found = use_paths(codes[path])
        # Bare paths through a child module (`registry::get`, `use env::Env`).
        for m in re.finditer(rf"(?<![:A-Za-z0-9_])({IDENT}(?:::{IDENT})+)", codes[path]):
            segs = m.group(1).split("::")
            if segs[0] in children:
                found.append(["self"] + segs)
        # `use crate::twin;` names a module: no edge by itself, and `twin::bottle::entry`
        # afterwards is a path through it.
        aliases = {}
        for p in found:
            absolute = resolve_rel(p, here)
            if absolute in mods and absolute != here:
                aliases[absolute[-1]] = absolute
        for m in re.finditer(rf"(?<![:A-Za-z0-9_])({IDENT}(?:::{IDENT})+)", codes[path]):
            segs = m.group(1).split("::")
            if segs[0] in aliases and segs[0] not in children:
                found.append(["crate", *aliases[segs[0]], *segs[1:]])
        for p in found:
            absolute = resolve_rel(p, here)
            if absolute is None or (absolute in mods and absolute[-1] in aliases):
                continue
            t = target(absolute)
            if t is not None and t != path and t in mods:
                edges.setdefault(path, set()).add(t)

    bad = []
    def rel(m):
        f = mods[m]
        return str(f.relative_to(ROOT)) if f.is_relative_to(ROOT) else str(f)
    for a, ts in sorted(edges.items()):
        for b in sorted(ts):
            if len(b) < len(a) and a[: len(b)] == b:
                bad.append(f"{rel(a)} refers up to {rel(b)}")
    # Cycles: Tarjan's strongly connected components.
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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
                sccs.append(comp)

    sys.setrecursionlimit(10000)
    for v in sorted(mods):
        if v not in index:
            visit(v)
    for comp in sccs:
        bad.append("cycle between " + ", ".join(sorted(rel(m) for m in comp)))
    return bad


def main() -> int:
    packages = crates()
    bad = check_folders(packages)
    for p in packages:
        bad.extend(check_files(Path(p["manifest_path"]).parent, p["name"]))
    for b in bad:
        print(b)
    if bad:
        print(f"{len(bad)} layering violation(s); see ARCHITECTURE.md, Layers", file=sys.stderr)
        return 1
    print("layers: no folder uses a higher one, no file cycle, no reference up a folder")
    return 0


if __name__ == "__main__":
    sys.exit(main())
