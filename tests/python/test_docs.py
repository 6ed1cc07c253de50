"""The documentation as a user meets it: every tutorial (and the README's quick starts) runs as
written, every relative link resolves, and the generated and hand-written reference pages say
what the code does.

The tutorials (docs/tutorials/*.md) are run page by page, each in a fresh folder laid out like a
checkout (the checkout's `examples/`, `sdk/` and `retarget/` linked in, so the paths the pages
name resolve; what the blocks write stays in the folder): every fenced ```bash block with the
built `dexforge` first on PATH, every ```python block with this interpreter, in page order. A
block preceded by `<!-- file: NAME -->` is written to NAME instead of run; one preceded by
`<!-- norun -->` (a long run, or one that needs what the test environment lacks) is skipped.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md"))
TUTORIAL_ORDER = ["first-environment.md", "first-task-file.md", "demonstrations.md", "scoring.md"]
# Pages run like the tutorials: the tutorials, and the README's quick starts.
RUNNABLE = [DOCS / "tutorials" / p for p in TUTORIAL_ORDER] + [ROOT / "README.md"]

BLOCK = re.compile(r"(?:<!-- (norun|file: \S+) -->\n)?^```(\w+)\n(.*?)^```", re.S | re.M)


def blocks(text: str):
    """The page's fenced blocks in order: (marker or None, language, body)."""
    for m in BLOCK.finditer(text):
        yield m.group(1), m.group(2), m.group(3)


def test_the_tutorials_are_the_four_jobs_in_order():
    assert [p.name for p in TUTORIALS] == sorted(TUTORIAL_ORDER)


@pytest.mark.parametrize("page", RUNNABLE, ids=lambda p: p.name)
def test_every_block_of_the_tutorial_runs(page, tmp_path, dexforge_bin):
    for name in ("examples", "sdk", "retarget"):
        (tmp_path / name).symlink_to(ROOT / name)
    bin_dir = tmp_path / ".bin"
    bin_dir.mkdir()
    (bin_dir / "dexforge").symlink_to(dexforge_bin)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env["PATH"]])
    ran = 0
    for marker, lang, body in blocks(page.read_text()):
        if marker == "norun":
            continue
        if marker and marker.startswith("file: "):
            (tmp_path / marker[len("file: "):]).write_text(body)
            continue
        if lang == "bash":
            args = ["bash", "-euo", "pipefail", "-c", body]
        elif lang == "python":
            args = [sys.executable, "-c", body]
        else:
            continue
        r = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"{page.name}: this {lang} block failed:\n{body}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
        ran += 1
    assert ran >= 3, f"{page.name}: only {ran} blocks ran"


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def doc_pages():
    return sorted(DOCS.rglob("*.md")) + [ROOT / "README.md", ROOT / "CONTRIBUTING.md"]


def test_every_relative_link_resolves():
    broken = []
    for page in doc_pages():
        text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.S | re.M)
        for target in LINK.findall(text):
            if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            if not (page.parent / path).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, "links to nothing:\n" + "\n".join(broken)


def generated(*args: str) -> str:
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "gen_docs_reference.py"), *args],
                       capture_output=True, text=True, env={**os.environ, "DEXFORGE_BIN": os.environ.get(
                           "DEXFORGE_BIN", str(ROOT / "target" / "release" / "dexforge"))})
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_the_generated_reference_pages_are_up_to_date(dexforge_bin):
    """docs/reference/cli.md (every subcommand's --help) and tasks.md (dexforge.spec of every
    task) are what scripts/gen_docs_reference.py writes from the code as it is."""
    generated("--check")


ALL_FIELDS = """
tasks = ["door"]
views = ["top"]
seeds = [0]
policy = "mlp"
mlp_actions = "standard"
train_steps = 10
eval_every = 5
rollouts = 2
eval_seed = 3
eval_scenes = "fixed"
horizon = 5
action_noise = 0.0
device = "cpu"
[dit]
execute = 5
[render]
quality = "fast"
size = 32
[demos]
n = 1
seed = 2
source = "expert"
whole_episodes = true
expert_noise = 0.1
labels = "expert"
paths = { door = "door.zarr" }
prepared = { door = "door-made.zarr" }
[[encoders]]
name = "mine"
python = "my_package.encoders:make"
kwargs = { layer = 11 }
id = "mine-v1"
label = "Mine"
[[encoders]]
name = "dino-vitb16"
weights = "w.pth"
heads = 2
[[encoders]]
name = "theirs"
supplied = true
"""


def keys(value, prefix=""):
    """Every key of a serialized spec, as dotted paths (`demos.n`; `encoders.name` for a key of
    each `[[encoders]]` table); the free-form `demos.paths`, `demos.prepared` and
    `encoders.kwargs` tables count as one key each."""
    out = set()
    for k, v in value.items():
        path = prefix + k
        out.add(path)
        if path in ("demos.paths", "demos.prepared", "encoders.kwargs"):
            continue
        if isinstance(v, dict):
            out |= keys(v, path + ".")
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                out |= keys(item, path + ".")
    return out


def test_every_eval_spec_key_is_documented(tmp_path):
    """A spec with every field set, as EvalSpec serializes it: each key is on
    docs/reference/eval-spec.md, written as `key` in a table row."""
    import dexforge._native as native

    path = tmp_path / "all.toml"
    path.write_text(ALL_FIELDS)
    fields = keys(json.loads(native.eval_spec_file(str(path))))
    assert {"tasks", "dit.obs_window", "demos.expert_noise", "encoders.supplied", "render.size"} <= fields
    page = (DOCS / "reference" / "eval-spec.md").read_text()
    documented = set(re.findall(r"^\| `([a-z_.]+)` \|", page, re.M))
    assert not fields - documented, f"not on eval-spec.md: {sorted(fields - documented)}"
    assert not documented - fields, f"on eval-spec.md but not in EvalSpec: {sorted(documented - fields)}"
