"""What ``import bipedctl`` and a simulation load: nothing the simulate path does not use."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

#: Modules a simulation never needs: figures, viewer, URDF writing, package metadata,
#: SciPy's linalg package (only its LAPACK wrappers are used) and NumPy's testing.
NOT_ON_THE_SIMULATE_PATH = (
    "scipy.linalg", "numpy.testing", "matplotlib", "meshcat", "yourdfpy", "trimesh",
    "scipy.spatial", "lxml",
    "email", "bipedctl.outputs.plots", "bipedctl.visualization", "bipedctl.gait.reference_analysis",
    "bipedctl.hzd.hzd_gait", "bipedctl.hzd.zero_dynamics", "bipedctl.hzd.design",
    "bipedctl.sweeps", "dask", "distributed", "pyarrow", "scipy.optimize",
    "mujoco", "bipedctl.plant.mujoco", "gymnasium", "bipedctl.envs",
)  # fmt: skip


def _loaded_after(code: str) -> set[str]:
    script = f"import json, sys\n{code}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    return set(json.loads(out.splitlines()[-1]))


@pytest.mark.slow
def test_a_simulation_imports_no_plotting_viewer_or_urdf_writer():
    loaded = _loaded_after(
        "import bipedctl as bc\nbc.simulate(bc.load_scenario('paper'))\n"
        "bc.Simulator(bc.load_scenario('paper').on_physical_floor())"
    )
    assert "bipedctl.hybrid.simulator" in loaded  # the probe ran
    assert loaded.isdisjoint(NOT_ON_THE_SIMULATE_PATH), loaded & set(NOT_ON_THE_SIMULATE_PATH)


def test_lazy_names_still_resolve():
    from bipedctl.gait import ReferenceAnalysis, analyze_reference
    from bipedctl.gait.reference_analysis import analyze_reference as direct

    assert analyze_reference is direct and ReferenceAnalysis.__name__ == "ReferenceAnalysis"


def test_the_lapack_solve_is_scipys_bit_for_bit():
    from scipy.linalg.lapack import dgesv

    from bipedctl.model.linalg import solve

    rng = np.random.default_rng(3)
    for n in range(1, 9):
        for _ in range(50):
            a, b = rng.standard_normal((n, n)), rng.standard_normal(n)
            assert np.array_equal(solve(a, b), dgesv(a, b)[2])
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        solve(np.zeros((3, 3)), np.ones(3))


@pytest.mark.slow
def test_the_animation_does_not_import_trimesh_for_a_viewer_it_cannot_use():
    from importlib.util import find_spec

    if find_spec("viser") is not None:
        pytest.skip("viser is installed: Pinocchio's Viser viewer may use trimesh")
    loaded = _loaded_after(
        "import tempfile, pathlib, bipedctl as bc\n"
        "from bipedctl.hybrid.trajectory import run_robot\n"
        "from bipedctl.visualization import write_html\n"
        "traj = bc.simulate(bc.load_scenario('paper'))\n"
        "write_html(run_robot(traj), traj, pathlib.Path(tempfile.mkdtemp()) / 'a.html')\n"
        "import pinocchio.visualize\n"
        "assert pinocchio.visualize.MeshcatVisualizer"
    )
    assert "pinocchio.visualize" in loaded
    assert "trimesh" not in loaded and "scipy.spatial" not in loaded


def test_the_solve_falls_back_to_scipy_linalg_when_the_wrappers_do_not_load(monkeypatch):
    from bipedctl.model import linalg

    def refuse(spec):
        raise ImportError("DLL load failed")

    monkeypatch.delitem(sys.modules, linalg._FLAPACK, raising=False)
    monkeypatch.setattr(linalg.importlib.util, "module_from_spec", refuse)
    linalg._gesv.cache_clear()
    try:
        assert linalg._load_flapack() is None
        np.testing.assert_array_equal(linalg.solve(np.eye(2) * 2, np.ones(2)), [0.5, 0.5])
        from scipy.linalg import lapack

        assert linalg._gesv() is lapack.dgesv
    finally:
        linalg._gesv.cache_clear()
