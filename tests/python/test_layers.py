"""The workspace's layering (ARCHITECTURE.md, "Layers"): no crate uses a crate of a higher folder,
no two files of a crate refer to each other round a circle, and no file refers up to the
lib.rs or mod.rs above it; and the checker that says so finds what it is meant to find."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "check_layers.py"


def checker():
    spec = importlib.util.spec_from_file_location("check_layers", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def crate(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        f = tmp_path / "src" / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
    return tmp_path


def test_the_workspace_keeps_its_layers():
    out = subprocess.run([sys.executable, str(SCRIPT)], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_circle_between_two_files_is_found(tmp_path):
    c = crate(tmp_path, {
        "lib.rs": "mod a;\nmod b;\npub use a::A;\n",
        "a.rs": "use crate::b::B;\npub struct A(B);\n",
        "b.rs": "pub struct B;\nfn f(_: crate::A) {}\n",
    })
    bad = checker().check_files(c, "t")
    assert any("cycle between" in b and "a.rs" in b and "b.rs" in b for b in bad), bad


def test_an_item_defined_in_lib_rs_and_used_below_is_a_reference_up(tmp_path):
    c = crate(tmp_path, {
        "lib.rs": "mod a;\npub enum Error { X }\n",
        "a.rs": "fn f() -> crate::Error { crate::Error::X }\n",
    })
    bad = checker().check_files(c, "t")
    assert any("a.rs refers up to" in b and "lib.rs" in b for b in bad), bad


def test_re_exports_are_followed_to_the_file_that_defines_the_item(tmp_path):
    c = crate(tmp_path, {
        "lib.rs": "mod error;\nmod a;\npub use error::Error;\n",
        "error.rs": "pub enum Error { X }\n",
        "a.rs": "use crate::Error;\nfn f() -> Error { Error::X }\n#[cfg(test)]\nmod tests {\n    use super::*;\n}\n",
    })
    assert checker().check_files(c, "t") == []
