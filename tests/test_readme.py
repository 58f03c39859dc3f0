"""The README's commands and example stay true."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_example_runs_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = _blocks("python")[0]
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    resp = namespace["resp"]
    assert (tmp_path / "open_loop_depth.png").stat().st_size > 1000
    # the perturbation excites the unstable pitch/heave mode: w and q grow
    assert abs(resp.states[3]).max() > 0.4


def test_readme_closed_loop_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = _blocks("python")[1]
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert abs(namespace["resp"].outputs[0][-1] - 3.0) < 0.03
    panels = [a.get_ylabel() for a in namespace["cplt"].figure.axes if a.get_visible()]
    assert panels[0] == "depth z [m]" and panels[-1] == "payload change [kg]"
    assert (tmp_path / "mass_change.png").stat().st_size > 10_000


def test_readme_commands_match_ci():
    bash = _blocks("bash")
    ci = (README.parent / ".ci" / "run").read_text()
    test_cmd = next(b.strip() for b in bash if "pytest" in b)
    install, run = (part.strip() for part in test_cmd.split("&&"))
    assert install in ci and run in ci
    assert any("supercav-ctrl" in b for b in bash)


def test_readme_own_controller_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = _blocks("python")[2]
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert abs(namespace["resp"].outputs[0][-1] - 3.0) < 0.01
    table = namespace["table"]
    assert len(table) == 6 and set(table["status"]) == {"ok"}
    assert len(set(table["iae"].round(9))) == 6


def test_readme_lists_every_doc_once():
    """"Where to read more" names each page of docs/ once, and only pages that exist."""
    text = README.read_text()
    section = text.split("## Where to read more", 1)[1].split("\n## ", 1)[0]
    listed = re.findall(r"^- `(docs/[^`]+\.md)`", section, flags=re.M)
    pages = sorted(f"docs/{p.name}" for p in (README.parent / "docs").glob("*.md"))
    assert sorted(listed) == pages, f"listed {listed}, docs/ has {pages}"


def test_readme_table_has_every_subcommand():
    from supercav_ctrl.cli.main import SUBCOMMANDS

    text = README.read_text()
    missing = [c for c in SUBCOMMANDS if f"`supercav-ctrl {c}" not in text]
    assert not missing, f"README's command table lacks {missing}"
