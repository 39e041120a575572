"""The package's layout: stages import only earlier stages, no import circles, a light
top-level import, and every subpackage says what it holds."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import cspace_geodesic

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "cspace_geodesic"
STAGES = {"core": 0, "robot": 1, "domains": 2, "reference": 3, "samples": 3, "data": 4,
          "field": 5, "training": 6, "planning": 7, "evaluation": 8, "viz": 9, "studies": 10,
          "cli": 11}
"""Pipeline order: a module may import its own stage and any stage with a lower number."""
HEAVY = ("torch", "ompl", "fcl", "pinocchio", "coal", "pytorch_kinematics", "matplotlib", "meshcat",
         "shapely")


def modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the package (viz/ is cspace_geodesic.viz)."""
    found = {}
    for root, prefix in ((PACKAGE, "cspace_geodesic"), (REPO / "viz", "cspace_geodesic.viz")):
        for path in root.rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([prefix, *parts])] = path
    return found


def imports(path: Path, name: str) -> list[tuple[str, bool]]:
    """(imported cspace_geodesic module or name, at module level?) for every import in a file,
    including the ones inside functions."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        out += [(t, id(node) in top) for t in targets if t.startswith("cspace_geodesic")]
    return out


def stage_of(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in STAGES else None


def test_every_module_belongs_to_a_stage():
    loose = [n for n in modules() if n != "cspace_geodesic" and stage_of(n) is None]
    assert not loose, f"modules outside the stage subpackages: {loose}"


def test_no_stage_imports_a_later_one():
    wrong = []
    for name, path in modules().items():
        own = stage_of(name)
        if own is None:
            continue
        for target, _ in imports(path, name):
            other = stage_of(target)
            if other is None or other == own:
                continue
            if STAGES[other] >= STAGES[own]:
                wrong.append(f"{name} ({own}) imports {target} ({other})")
    assert not wrong, "\n".join(wrong)


def test_no_import_circles():
    mods = modules()
    # a module imports its parent packages anyway: those are not edges of a circle
    graph = {n: {t for t, _ in imports(p, n) if t in mods and not n.startswith(t)}
             for n, p in mods.items()}
    # a package __init__ re-exports lazily; importing it never imports its modules
    state: dict[str, int] = {}
    cycles = []

    def visit(n: str, trail: list[str]) -> None:
        state[n] = 1
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                cycles.append(" -> ".join(trail[trail.index(m):] + [m]))
            elif m not in state:
                visit(m, trail + [m])
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])
    assert not cycles, "\n".join(cycles)


def test_top_level_import_loads_no_heavy_library():
    code = ("import sys, cspace_geodesic, cspace_geodesic.domains, cspace_geodesic.robot; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout.strip()
    assert out == "", f"import cspace_geodesic loaded {out}"


def test_2d_use_loads_no_robot_stack():
    code = ("import sys, cspace_geodesic as cg; d = cg.load_domain('non_convex'); "
            "cg.ExactPolygonReference; cg.TrainConfig; cg.Field; "
            "print(','.join(m for m in ('ompl', 'pinocchio', 'coal', 'pytorch_kinematics') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout.strip()
    assert out == "", f"2D use loaded {out}"


@pytest.mark.parametrize("name", sorted(cspace_geodesic.__all__))
def test_public_names_resolve(name):
    assert getattr(cspace_geodesic, name) is not None


def test_unknown_public_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_name"):
        cspace_geodesic.no_such_name  # noqa: B018


def test_every_subpackage_says_what_it_holds():
    for stage in STAGES:
        init = (REPO / "viz" if stage == "viz" else PACKAGE / stage) / "__init__.py"
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc) > 40, f"{init}: no docstring saying what the stage holds"


def test_viz_is_installed_inside_the_package():
    import cspace_geodesic.viz.replay as replay

    assert replay.__name__ == "cspace_geodesic.viz.replay"
    assert Path(replay.__file__).resolve().parent == REPO / "viz"


def test_every_experiment_script_imports():
    """Each script of experiments/ (its folders included) imports (without running) against the
    current layout, from its own folder as ``python experiments/F/S.py`` runs it; the
    package's mplib runner in mplib's own environment, where that is installed."""
    scripts = sorted(str(p.relative_to(REPO)) for p in (REPO / "experiments").rglob("*.py")
                     if "results" not in p.parts)
    assert len(scripts) > 10
    from cspace_geodesic.evaluation.mplib_baseline import RUNNER, mplib_python

    mplib = mplib_python()
    if mplib is not None:
        subprocess.run([str(mplib), "-c", f"import sys; sys.path.insert(0, {str(RUNNER.parent)!r})"
                        "; import mplib_runner"], check=True, cwd=REPO)
    code = ("import importlib.util, sys; bad = []\n"
            f"for path in {scripts!r}:\n"
            "    sys.path.insert(0, path.rsplit('/', 1)[0])\n"
            "    spec = importlib.util.spec_from_file_location(path.replace('/', '_')[:-3], path)\n"
            "    try:\n        spec.loader.exec_module(importlib.util.module_from_spec(spec))\n"
            "    except Exception as exc:\n        bad.append(f'{path}: {exc!r}')\n"
            "    sys.path.pop(0)\n"
            "print('\\n'.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout.strip()
    assert out == "", out


def test_every_study_file_reads():
    """Each study file of experiments/ names a runner and fields its Config takes."""
    from cspace_geodesic.studies.study_file import read_study

    studies = sorted((REPO / "experiments").rglob("*.toml"))
    assert len(studies) >= 10
    for path in studies:
        study = read_study(path)
        assert study.out.parts[0] in ("experiments", "runs"), path
