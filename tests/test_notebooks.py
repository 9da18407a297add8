"""The research notebooks in notebooks/ run end to end in fast mode.

Each notebook is executed with nbclient on the default ``python3`` kernel of
ipykernel, with ``INTERVALCDPR_NB_FAST=1`` (coarse settings, short time
limits), ``MPLBACKEND=Agg``, the figures in a temporary folder and this
checkout first on ``PYTHONPATH`` (so the kernel imports the working tree, not
an installed copy). The test skips only when no kernel can start, and says so.
"""
import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
CASES = ROOT.parent / "shared" / "cases"
KERNEL = "python3"
#: notebooks that read an expected-result file of ../shared/cases
NEEDS_CASES = {"berti2012-ex1.ipynb", "carricato2012-4cable.ipynb", "khalilpour2012-3rpr-sensitivity.ipynb"}

def _notebooks():
    return sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))


@pytest.fixture(scope="module")
def nb_env(tmp_path_factory):
    """The kernel's environment; skips (with the reason) if no kernel can start."""
    try:
        import nbclient  # noqa: F401
        import nbformat  # noqa: F401
        from jupyter_client.manager import start_new_kernel
    except ImportError as exc:   # part of the test extra: a missing package is a failure, not a skip
        pytest.fail(f"the notebook test needs nbclient, nbformat and ipykernel (pip install '.[test]'): {exc}")
    env = {"INTERVALCDPR_NB_FAST": "1", "MPLBACKEND": "Agg",
           "INTERVALCDPR_NB_OUT": str(tmp_path_factory.mktemp("notebook-figures")),
           "PYTHONPATH": os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        try:
            km, kc = start_new_kernel(kernel_name=KERNEL, startup_timeout=60, cwd=str(NOTEBOOKS))
        except Exception as exc:  # noqa: BLE001 - any failure to start is reported as the skip reason
            pytest.skip(f"no Jupyter kernel can start (kernel {KERNEL!r}): {type(exc).__name__}: {exc}")
        kc.stop_channels()
        km.shutdown_kernel(now=True)
        yield env
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def test_there_are_notebooks():
    assert set(_notebooks()) >= {"berti2012-ex1.ipynb", "carricato2012-4cable.ipynb", "ipanema-wfw.ipynb",
                                 "khalilpour2012-3rpr-sensitivity.ipynb", "cogiro-visual-servoing.ipynb",
                                 "cogiro-sagging.ipynb"}


def test_notebooks_are_committed_without_outputs():
    import nbformat

    for name in _notebooks():
        nb = nbformat.read(str(NOTEBOOKS / name), as_version=4)
        nbformat.validate(nb)
        assert nb.metadata["kernelspec"]["name"] == KERNEL, name
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, f"{name}: a cell has outputs"


@pytest.mark.parametrize("name", _notebooks())
def test_notebook_runs_in_fast_mode(name, nb_env):
    import nbformat
    from nbclient import NotebookClient

    if name in NEEDS_CASES and not CASES.is_dir():
        pytest.skip(f"{name} reads the expected results in {CASES}, which is not present")
    nb = nbformat.read(str(NOTEBOOKS / name), as_version=4)
    client = NotebookClient(nb, kernel_name=KERNEL, timeout=120, resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()    # raises CellExecutionError (with the traceback) if a cell fails
    printed = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "fast mode: True" in printed, f"{name} did not pick up INTERVALCDPR_NB_FAST"
