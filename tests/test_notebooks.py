"""The design-session notebooks run from top to bottom (committed without outputs) and show
their figures."""

import re
from pathlib import Path

import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

#: A code cell draws if it makes a figure or calls a plotting function or method.
DRAWS = re.compile(r"\bplt\.(subplots|figure)\(|\bplot_\w+\(|\.plot\(")
#: What a notebook shows for a figure pyplot holds with nothing drawn on it.
EMPTY_FIGURE = re.compile(r"<Figure size \S+ with 0 Axes>")


def test_drawing_cells_are_recognized():
    draws = ["fig, ax = plt.subplots()", "fr.plot_bode_vs_ideal(De, 0.95)", "resp.plot()",
             "sc.plotting.plot_response(resp)"]
    assert all(DRAWS.search(src) for src in draws)
    assert not any(DRAWS.search(src) for src in ["print(plot)", "res.summary()", "plotting = 1"])


def _texts(output):
    if output.get("output_type") == "stream":
        yield output.get("text", "")
    for value in output.get("data", {}).values():
        if isinstance(value, str):
            yield value


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 2


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None
    first, last = nb.cells[0].source, nb.cells[-1].source
    assert "What you will learn" in first and "What to try next" in last


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes_and_shows_its_figures(path, tmp_path, monkeypatch):
    """Every cell runs; each cell that draws shows a PNG, and no output is an empty figure."""
    from nbclient import NotebookClient

    # The kernel inherits the environment: with the Agg backend the tests use (conftest)
    # a notebook shows no figure at all; the inline backend is what a user's kernel has.
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        for output in cell.outputs:
            for text in _texts(output):
                assert not EMPTY_FIGURE.search(text), f"cell {i} shows an empty figure: {text}"
        if DRAWS.search(cell.source):
            assert any("image/png" in o.get("data", {}) for o in cell.outputs), \
                f"cell {i} draws but shows no figure:\n{cell.source}"
