"""Execute every notebook (jupytext py:percent files in notebooks/) in a fresh kernel, as
Jupyter does (ipykernel's default inline backend, no MPLBACKEND), and check what it shows:

* each notebook ends in assert cells that check its numbers, so a notebook that runs but
  computes the wrong thing fails here;
* every plotting cell (one that calls a ``plot_*`` helper or ``new_figure``) produced an
  ``image/png`` output, so a figure that would print ``<Figure size ...>`` instead of showing
  fails here too;
* a small notebook shows the helpers' figures as PNG under the inline backend and under
  ``Agg`` alike, without pyplot (nothing accumulates in pyplot's figure list), and
  nbconvert's HTML export embeds them (when nbconvert is installed).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("[0-9]*.py"))
#: a code cell that draws: it calls a plotting helper or makes a figure
PLOTTING = re.compile(r"\b(plot_\w+|new_figure)\(")


def _execute(notebook, tmp_path: Path, backend: str | None = None):
    """Run ``notebook`` in a fresh python3 kernel; ``backend=None`` leaves matplotlib's to the kernel (inline)."""
    nbclient = pytest.importorskip("nbclient")
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)  # the kernel inherits this process's environment
    try:
        client = nbclient.NotebookClient(notebook, timeout=900, kernel_name="python3",
                                         resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
    finally:
        os.environ.clear()
        os.environ.update(saved)
    return notebook


def _outputs(cell) -> set[str]:
    kinds = set()
    for out in cell.get("outputs", []):
        kinds.update(out.get("data", {}))
    return kinds


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes_and_shows_every_figure(path: Path, tmp_path: Path) -> None:
    jupytext = pytest.importorskip("jupytext")
    notebook = _execute(jupytext.read(path), tmp_path)
    plotting = [c for c in notebook.cells if c.cell_type == "code" and PLOTTING.search(c.source)]
    assert plotting, f"{path.name} has no plotting cell"
    blind = [c.source.splitlines()[0] for c in plotting if "image/png" not in _outputs(c)]
    assert not blind, f"{path.name}: plotting cells without an image/png output: {blind}"


_SMALL = '''\
# %%
import matplotlib
from auv_symbolic.examples import liu2022
from auv_symbolic.plotting.spectra import plot_law_spectrum
fig = plot_law_spectrum(liu2022.design())
fig

# %%
from auv_symbolic.plotting import new_figure
fig2, ax = new_figure()
ax.plot([0, 1], [1, 0])
ax.set_xlabel("$t$ (s)")
fig2

# %%
import matplotlib.pyplot as plt
print(matplotlib.get_backend(), len(plt.get_fignums()))
'''


@pytest.fixture(scope="module", params=[None, "Agg"], ids=["inline", "Agg"])
def small(request, tmp_path_factory):
    """The small notebook executed under the inline backend (Jupyter's default) and under Agg."""
    jupytext = pytest.importorskip("jupytext")
    return request.param, _execute(jupytext.reads(_SMALL, fmt="py:percent"), tmp_path_factory.mktemp("nb"),
                                   request.param)


def test_a_cell_ending_in_a_figure_shows_it_as_png(small) -> None:
    backend, notebook = small
    first, second, last = (c for c in notebook.cells if c.cell_type == "code")
    for cell in (first, second):
        assert "image/png" in _outputs(cell), cell.source
        png = next(o["data"]["image/png"] for o in cell.outputs if "image/png" in o.get("data", {}))
        assert len(png) > 1000  # base64 of a real picture
    backend_name, figures = last.outputs[0]["text"].split()
    assert figures == "0"  # nothing registered with pyplot
    assert ("inline" in backend_name) == (backend is None)


def test_exported_html_embeds_the_figures(small) -> None:
    nbconvert = pytest.importorskip("nbconvert")  # the notebooks extra brings it
    html, _ = nbconvert.HTMLExporter().from_notebook_node(small[1])
    assert html.count("data:image/png;base64,") >= 2
