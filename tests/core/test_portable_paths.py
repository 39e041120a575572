"""Results written without machine paths (core/portable_paths.py), and none committed."""

from __future__ import annotations

import subprocess
from pathlib import Path

from cspace_geodesic.core.portable_paths import TEXT_SUFFIXES, portable, portable_text
from cspace_geodesic.core.provenance import stamped

REPO = Path(__file__).resolve().parents[2]


def test_paths_in_and_beside_the_checkout_become_relative_others_keep_their_name():
    repo = Path("/srv/x/main")
    assert portable_text("/srv/x/main/robots/panda.toml", repo) == "robots/panda.toml"
    assert portable_text("/srv/x/main", repo) == "."
    assert portable_text("/srv/x/shared/mbm/a.yaml", repo) == "../shared/mbm/a.yaml"
    assert portable_text("/tmp/cache3/p-1.npz", repo) == "<external>/p-1.npz"
    assert (portable_text("7 obstacles from /srv/x/shared/s.yaml; goal", repo)
            == "7 obstacles from ../shared/s.yaml; goal")
    for text in ("s/query", "1/3 of 300 /s", "https://github.com/a/b", "runs/mbm/x.toml",
                 "d / ‖x − g‖", "/"):
        assert portable_text(text, repo) == text
    assert portable({"a": ["/tmp/q/r.json", 3, None], "/srv/x/main/k": 1.5}, repo) == {
        "a": ["<external>/r.json", 3, None], "k": 1.5}


def test_only_the_shared_sibling_is_written_relative_wherever_the_checkout_lives(tmp_path):
    """A checkout under a temporary parent (as a clean clone is): its own files and ``../shared``
    become relative, anything else beside it (a cache, another clone) or elsewhere in /tmp
    becomes ``<external>/NAME``. Shown to fail with the rule before issue 39 (everything under
    the checkout's parent relative): ``../.cache/p.npz`` and ``../c/d.npz`` came back."""
    repo = tmp_path / "checkout"
    assert portable_text(str(repo / "robots" / "ur5.toml"), repo) == "robots/ur5.toml"
    shared = str(tmp_path / "shared" / "mbm" / "a.yaml")
    assert portable_text(shared, repo) == "../shared/mbm/a.yaml"
    assert portable_text(str(tmp_path / ".cache" / "p.npz"), repo) == "<external>/p.npz"
    assert portable_text(str(tmp_path / "c" / "d.npz"), repo) == "<external>/d.npz"
    assert portable_text(str(tmp_path / "shared-not" / "e.json"), repo) == "<external>/e.json"
    assert portable_text(str(tmp_path / "checkout2" / "f.json"), repo) == "<external>/f.json"
    root = Path("/tmp/checkout")  # a checkout straight under /tmp: /tmp/c is not beside-ok
    assert portable_text("/tmp/c/d.npz", root) == "<external>/d.npz"
    assert portable_text("/tmp/shared/mbm/x.yaml", root) == "../shared/mbm/x.yaml"


def test_results_written_into_the_results_folder_hold_no_absolute_path(tmp_path,
                                                                      monkeypatch):
    """write_json makes a stamped result portable inside experiments/results only; a user's
    folder elsewhere keeps its absolute paths (its re-run command must still work)."""
    import json

    from cspace_geodesic.core import portable_paths
    from cspace_geodesic.core.atomic_io import write_json

    monkeypatch.setattr(portable_paths, "RESULTS", tmp_path / "results")
    row = stamped({"scene": str(REPO / "robots" / "panda.toml"), "cache": "/tmp/c/d.npz"},
                  {"out": REPO / "experiments" / "results" / "x.json"})
    write_json(tmp_path / "results" / "r.json", row)
    back = json.loads((tmp_path / "results" / "r.json").read_text())
    assert back["scene"] == "robots/panda.toml" and back["cache"] == "<external>/d.npz"
    assert back["provenance"]["config"]["out"] == "experiments/results/x.json"
    write_json(tmp_path / "mine" / "r.json", row)
    mine = json.loads((tmp_path / "mine" / "r.json").read_text())
    assert mine["scene"] == str(REPO / "robots" / "panda.toml") and mine["cache"] == "/tmp/c/d.npz"


def test_no_committed_result_holds_an_absolute_path():
    """Every tracked text file under experiments/results is already portable (else
    `cspace-geodesic results check --portable` rewrites it)."""
    files = subprocess.run(["git", "ls-files", "experiments/results"], cwd=REPO, check=True,
                           capture_output=True, text=True).stdout.split()
    leaks = [f for f in files if Path(f).suffix in TEXT_SUFFIXES
             and portable_text((REPO / f).read_text()) != (REPO / f).read_text()]
    assert files and not leaks, leaks
