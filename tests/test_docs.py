"""The README and docs/ still describe the code: every shell command they show names a script,
module, make target or subcommand that exists and only `--flags` its `--help` lists; every
relative link resolves; every source path, dotted name and `Class.attribute` they cite exists;
and the README's Python example runs."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import cspace_geodesic

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md")), REPO / "experiments/README.md",
        *sorted((REPO / "experiments").glob("*/README.md"))]
BIN = Path(sys.executable).parent
"""Where the docs' `.venv/bin/...` executables are: beside the interpreter running the tests."""
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.S | re.M)
FLAG = re.compile(r"(?<![\w-])--[A-Za-z][\w-]*")
SUBPACKAGES = ("core", "robot", "domains", "samples", "reference", "data", "field", "training",
               "planning", "evaluation")

# One interpreter answers every `--help` of the CLI and the experiment scripts (they import
# torch): argv is [driver, JSON list of (key, script or None, subcommand or None)]. The CLI is
# cspace_geodesic.cli.app.main, the parser and dispatch behind the console script.
NESTED = {"results"}
"""cspace-geodesic subcommands whose first argument is an action with options of its own."""
DRIVER = """
import contextlib, importlib, io, json, runpy, sys
out = {}
for key, script, sub in json.loads(sys.argv[1]):
    buf = io.StringIO()
    code = 0
    if script:
        sys.argv = [script, "--help"]
        sys.path.insert(0, script.rsplit("/", 1)[0])
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            if script:
                runpy.run_path(script, run_name="__main__")
            else:
                cli = importlib.import_module("cspace_geodesic.cli.app")
                code = cli.main([*sub.split(), "--help"] if sub else ["--help"])
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    except BaseException as e:
        code, buf = 1, io.StringIO(repr(e))
    out[key] = {"code": code, "text": buf.getvalue()}
print(json.dumps(out))
"""


def strip_code(text: str) -> str:
    return FENCE.sub("", text)


def doc_commands(md: Path) -> list[str]:
    """Every shell command of a markdown file: each line of a ```bash block (continuations
    joined, comments dropped) and each inline code span that starts like a command."""
    text = md.read_text()
    found = []
    for m in FENCE.finditer(text):
        if m.group(1) not in ("bash", "sh", "shell"):
            continue
        for raw in m.group(2).replace("\\\n", " ").splitlines():
            line = re.sub(r"\s#.*$", "", raw).rstrip()
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            if raw[:1].isspace() and found and line.lstrip()[:1] in "[-(":
                found[-1] += " " + line.strip()
            else:
                found.append(line.strip())
    for m in re.finditer(r"`([^`]+)`", strip_code(text)):
        span = " ".join(m.group(1).split())
        first = re.sub(r"^(\w+=\S*\s+)*", "", span).split(" ")[0]
        if (first in ("cspace-geodesic", "python") or span.startswith("make ")
                or first.startswith(".venv/bin/")
                or re.fullmatch(r"experiments/\w+\.py", first)
                or ("experiments" in (md.parent.name, md.parent.parent.name)
                    and re.fullmatch(r"\w+\.py", first))):
            found.append(span)
    return found


def parse(command: str, md: Path) -> tuple[list[str], tuple | None]:
    """(problems, help key) of one command; the key says which `--help` lists its flags."""
    try:
        tokens = shlex.split(command)
    except ValueError:
        tokens = command.split()
    while tokens and re.fullmatch(r"\w+=\S*", tokens[0]):
        tokens = tokens[1:]
    problems = [f"{command!r}: {t} not found" for t in tokens
                if re.fullmatch(r"robots/[\w/.-]+\.toml", t) and not (REPO / t).exists()]
    if not tokens:
        return [f"{command!r}: empty"], None
    head, rest = tokens[0], tokens[1:]
    if head.startswith(".venv/bin/"):
        head = head.removeprefix(".venv/bin/")
        if not (BIN / head).exists():
            return problems + [f"{command!r}: no {head} in {BIN}"], None
    sub = rest[0] if rest and re.fullmatch(r"[a-z][a-z-]*", rest[0]) else None
    if head.endswith("cspace-geodesic") and sub in NESTED and len(rest) > 1:
        sub = f"{sub} {rest[1]}"  # `results check`: the action's own options
    if head == "make":
        targets = re.findall(r"^([\w-]+):", (REPO / "Makefile").read_text(), re.M)
        if sub not in targets:
            problems.append(f"{command!r}: no make target {sub!r}")
        return problems, None
    if head == "cspace-geodesic":
        if not (BIN / head).exists():
            problems.append(f"{command!r}: the console script is not installed in {BIN}")
        if sub == "study":
            problems += study_problems(command, rest)
        return problems, ("cli", sub)
    if head.startswith("python"):
        if not rest:
            return problems + [f"{command!r}: python without a script"], None
        if rest[:1] == ["-m"]:
            if importlib.util.find_spec(rest[1]) is None:
                return problems + [f"{command!r}: no module {rest[1]}"], None
            return problems, ("module", rest[1])
        head = rest[0] if rest else ""
    if head.endswith(".py"):
        script = (REPO / head) if "/" in head else (md.parent / head)
        if not script.is_file():
            return problems + [f"{command!r}: no script {head}"], None
        return problems, ("script", str(script.resolve()))
    if (BIN / head).exists():
        return problems, ("tool", head, sub)
    return problems + [f"{command!r}: not a command these docs may show"], None


def study_problems(command: str, rest: list[str]) -> list[str]:
    """A ``cspace-geodesic study FILE [--set F=V ...]`` command whose study file is missing or
    does not read with its overrides (a placeholder such as ROBOT is not checked)."""
    from cspace_geodesic.core.errors import InputError
    from cspace_geodesic.studies.study_file import read_study

    if len(rest) < 2 or not rest[1].endswith(".toml") or re.search(r"[A-Z]{3,}", rest[1]):
        return []
    overrides = [rest[k + 1] for k in range(len(rest) - 1) if rest[k] == "--set"]
    try:
        read_study(REPO / rest[1], overrides)
    except InputError as exc:
        return [f"{command!r}: {exc}"]
    return []


def help_texts(keys: set[tuple]) -> dict[tuple, tuple[int, str]]:
    """(exit status, text) of `--help` for each key, each asked once."""
    jobs, out = [], {}
    for key in sorted(keys, key=str):
        if key[0] == "cli":
            jobs.append((json.dumps(key), None, key[1]))
        elif key[0] == "script":
            text = Path(key[1]).read_text()
            if "parse_args(" not in text and "parse_known_args(" not in text:
                out[key] = (1, "takes no options (no argparse): running it would run it")
            else:
                jobs.append((json.dumps(key), key[1], None))
        else:
            argv = ([sys.executable, "-m", key[1]] if key[0] == "module"
                    else [str(BIN / key[1]), *([key[2]] if key[2] else [])])
            p = subprocess.run([*argv, "--help"], capture_output=True, text=True, timeout=60)
            out[key] = (p.returncode, p.stdout + p.stderr)
    if jobs:
        p = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(jobs)], cwd=REPO,
                           capture_output=True, text=True, timeout=180)
        assert p.returncode == 0, p.stderr[-2000:]
        for k, v in json.loads(p.stdout.splitlines()[-1]).items():
            out[tuple(json.loads(k))] = (v["code"], v["text"])
    return out


def check_commands(commands: list[tuple[Path, str]]) -> list[str]:
    """Problems of these commands: missing scripts, modules, targets, subcommands or flags."""
    problems, needed = [], {}
    for md, command in commands:
        found, key = parse(command, md)
        problems += [f"{md.relative_to(REPO)}: {p}" for p in found]
        if key is not None:
            needed.setdefault(key, []).append((md, command))
    helps = help_texts({k for k, v in needed.items()
                        if k[0] == "cli" or any(FLAG.search(c) for _, c in v)})
    for key, (code, text) in helps.items():
        if key[0] in ("cli", "script"):  # argparse: the usage block lists every option
            text = text.split("\n\n")[0]
        for md, command in needed[key]:
            where = f"{md.relative_to(REPO)}: {command!r}"
            if code != 0:
                problems.append(f"{where}: --help exited {code}: {text.strip()[-300:]}")
                continue
            problems += [f"{where}: {f} is not in its --help" for f in FLAG.findall(command)
                         if f != "--help" and not re.search(rf"(?<![\w-]){f}(?![\w-])", text)]
    return problems


def test_docs_show_the_commands() -> None:
    readme = doc_commands(REPO / "README.md")
    for expected in ("make demo", "make test", *(f"cspace-geodesic {c}" for c in (
            "train", "query", "sample", "check", "plan", "compare", "view"))):
        assert any(c.startswith(expected) for c in readme), f"README lacks {expected!r}"
    assert sum(len(doc_commands(md)) for md in DOCS) > 50


def test_doc_commands_exist_with_their_flags() -> None:
    commands = [(md, c) for md in DOCS for c in doc_commands(md)]
    problems = check_commands(commands)
    assert not problems, "\n".join(problems)


def test_the_command_check_can_fail() -> None:
    md = REPO / "README.md"
    problems = check_commands([
        (md, "cspace-geodesic train non_convex --goal 0,0 --no-such-flag 1"),
        (md, "cspace-geodesic no-such-command --quiet"),
        (md, "OMP_NUM_THREADS=1 .venv/bin/python experiments/no_such_script.py --quick"),
        (md, ".venv/bin/python experiments/trust/distance_margins.py robots/none.toml "
             "--no-such-flag"),
        (md, "make no-such-target"),
        (md, ".venv/bin/cspace-geodesic study experiments/mbm/no_such_study.toml"),
        (md, "cspace-geodesic study experiments/mbm/benchmark.toml --set plan.no_such_field=1"),
    ])
    for needle in ("--no-such-flag is not", "no-such-command", "no script", "robots/none.toml",
                   "no make target", "no_such_study.toml: file not found",
                   "unknown field(s) ['no_such_field']"):
        assert any(needle in p for p in problems), (needle, problems)
    assert sum("--no-such-flag is not" in p for p in problems) == 2


def slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return text.replace(" ", "-")


def anchors(md: Path) -> set[str]:
    """The anchors of a markdown file's headings (a repeated heading gets -1, -2, ...)."""
    found, counts = set(), {}
    for heading in re.findall(r"^#+\s+(.*)$", strip_code(md.read_text()), re.M):
        s = slug(heading)
        n = counts[s] = counts.get(s, -1) + 1
        found.add(s if n == 0 else f"{s}-{n}")
    return found


def test_relative_links_resolve() -> None:
    problems = []
    for md in DOCS:
        text = re.sub(r"`[^`]*`", "", strip_code(md.read_text()))
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, anchor = target.partition("#")
            file = (md.parent / path).resolve() if path else md
            if not file.exists():
                problems.append(f"{md.relative_to(REPO)}: {target} does not exist")
            elif anchor and file.suffix == ".md" and anchor not in anchors(file):
                problems.append(f"{md.relative_to(REPO)}: no heading #{anchor} in {path or md}")
    assert not problems, "\n".join(problems)


def resolve_name(dotted: str) -> object:
    """The object a dotted name names: the longest importable module, then attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def public_class(name: str) -> object | None:
    for package in ("cspace_geodesic", *(f"cspace_geodesic.{s}" for s in SUBPACKAGES)):
        module = importlib.import_module(package)
        if name in module.__all__:
            return getattr(module, name)
    return None


def test_cited_paths_and_names_exist() -> None:
    problems = []
    for md in DOCS:
        for span in re.findall(r"`([^`\s]+)`", strip_code(md.read_text())):
            where = f"{md.relative_to(REPO)}: `{span}`"
            if re.fullmatch(r"[\w/.]+\.py", span):
                roots = (md.parent, REPO, REPO / "cspace_geodesic")
                if not any((root / span).is_file() for root in roots):
                    problems.append(f"{where}: no such file")
            elif m := re.match(r"(cspace_geodesic(?:\.\w+)+)", span):
                try:
                    resolve_name(m.group(1))
                except (ImportError, AttributeError) as e:
                    problems.append(f"{where}: {e!r}")
            elif m := re.match(r"cg\.(\w+)", span):
                if m.group(1) not in cspace_geodesic.__all__:
                    problems.append(f"{where}: not exported by cspace_geodesic")
            elif (m := re.fullmatch(r"([A-Z]\w+)\.(\w+)", span)) and (
                    cls := public_class(m.group(1))) is not None:
                attr = m.group(2)
                if not (hasattr(cls, attr) or attr in getattr(cls, "__dataclass_fields__", {})
                        or f"self.{attr}" in inspect.getsource(cls)):
                    problems.append(f"{where}: {m.group(1)} has no {attr}")
    assert not problems, "\n".join(problems)


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path: Path) -> None:
    blocks = [m.group(2) for m in FENCE.finditer((REPO / "README.md").read_text())
              if m.group(1) == "python"]
    assert len(blocks) == 1 and len(blocks[0].splitlines()) <= 15
    p = subprocess.run([sys.executable, "-c", blocks[0]], cwd=tmp_path, capture_output=True,
                       text=True, timeout=180, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "runs/example/model.json").is_file()
