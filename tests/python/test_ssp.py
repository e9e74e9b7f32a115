"""`cosim export-ssp` read by the other SSP importers: the two-mass Jacobi system
(examples/two_mass/jacobi.json with constant inputs, which is what both peers' fixed-step
algorithms do) exported to an .ssp and run from that archive in ecos (ecospy) and libcosim
(libcosimpy) for 100 steps of 1e-3: every recorded value equal to cosim's run of the JSON
within 1e-12 (the same FMU binary does the same arithmetic; the bound only admits a different
summation order in a host). The peers take the FMUs, connections and parameter values from the
SSD alone; the step is given to them, as SSP has none.

Every SSD that export-ssp writes for the two-mass examples also validates against the SSP 1.0
XSDs that FMPy ships (fmpy/ssp/schema, read with lxml); the Rust tests (orchestrator/tests/ssp.rs)
check the same structure without them. FMPy's own SSP simulation (fmpy.ssp.simulate_ssp,
0.3.32) does step co-simulation FMUs but cannot run these systems: it fails on an input
connector left unconnected (B.x_other; an UnboundLocalError in get_connections), ignores the
SSD's ParameterBindings and starts every connector at 0.0; the test below pins that.

ecospy's shared library needs libtbb.so.12 from the `tbb` wheel, loaded first (RTLD_GLOBAL).
"""

import csv
import ctypes
import json
import pathlib
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from conftest import COSIM_BIN, ROOT, cosim_run, fmu_path

H = 1e-3
STEPS = 100
NAMES = ["A.x", "A.v", "B.x", "B.v", "A.F_c"]


def load_tbb():
    lib = pathlib.Path(sys.prefix) / "lib" / "libtbb.so.12"
    if not lib.exists():
        pytest.fail(f"{lib} is missing: the venv must install the `tbb` wheel (requirements.txt)")
    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)


@pytest.fixture
def exported(tmp_path):
    """(cosim's rows after each of STEPS steps, columns NAMES; the .ssp exported from the same
    JSON)."""
    spec = json.loads((ROOT / "examples" / "two_mass" / "jacobi.json").read_text())
    osc = str(pathlib.Path(fmu_path("oscillator")).resolve())
    for f in spec["fmus"].values():
        f["path"] = osc
    spec["master"].update({"inputs": "constant", "step": H, "stop": STEPS * H})
    spec["output"] = {"path": "run.csv", "variables": NAMES}
    system = tmp_path / "system.json"
    system.write_text(json.dumps(spec, indent=2))
    cosim_run(system)
    with open(tmp_path / "run.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time"] + NAMES
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    assert len(data) == STEPS + 1
    ssp = tmp_path / "system.ssp"
    out = subprocess.run(
        [str(COSIM_BIN), "export-ssp", str(system), "-o", str(ssp)], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    return data[1:, 1:], ssp


def assert_same(ours, theirs, peer):
    assert theirs.shape == ours.shape, (theirs.shape, ours.shape)
    for j, n in enumerate(NAMES):
        err = np.abs(ours[:, j] - theirs[:, j]).max()
        print(f"{peer} {n}: max |diff| {err:.3e}")
        assert err <= 1e-12, f"{peer}: {n} differs by {err:e}"
    # Not a trivial agreement: B is driven through the coupling and moves.
    assert np.abs(ours[:, 2]).max() > 1e-3


def test_ecos_runs_the_exported_ssp_like_cosim(exported):
    ours, ssp = exported
    load_tbb()
    from ecospy import EcosSimulation

    ecos = lambda n: n.replace(".", "::", 1)  # noqa: E731 - ecos names are "instance::variable"
    rows = []
    with EcosSimulation(ssp_path=str(ssp), step_size=H) as sim:
        # ecos applies a parameter set only when named here; export-ssp names every
        # component's set after the system (the JSON file's stem).
        sim.init(parameter_set="system")
        for _ in range(STEPS):
            sim.step()
            rows.append([sim.get_real(ecos(n)) for n in NAMES])
    assert_same(ours, np.array(rows), "ecos")


def test_libcosim_runs_the_exported_ssp_like_cosim(exported):
    ours, ssp = exported
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ex = CosimExecution.from_ssp_file(str(ssp), step_size=int(round(H * 1e9)))
    assert ex.num_slaves() == 2
    index, vrs = {}, {}
    for inst in ["A", "B"]:
        index[inst] = ex.slave_index_from_instance_name(inst)
        vrs[inst] = {v.name.decode(): v.reference for v in ex.slave_variables(index[inst])}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    split = [(index[n.split(".")[0]], vrs[n.split(".")[0]][n.split(".")[1]]) for n in NAMES]
    rows = []
    for _ in range(STEPS):
        ex.step()
        rows.append([obs.last_real_values(i, [vr])[0] for i, vr in split])
    assert_same(ours, np.array(rows), "libcosim")


def export(tmp_path, name):
    """examples/two_mass/NAME.json (FMU paths made absolute) exported; the .ssp's path."""
    spec = json.loads((ROOT / "examples" / "two_mass" / f"{name}.json").read_text())
    osc = str(pathlib.Path(fmu_path("oscillator")).resolve())
    for f in spec["fmus"].values():
        f["path"] = osc
    system = tmp_path / f"{name}.json"
    system.write_text(json.dumps(spec))
    ssp = tmp_path / f"{name}.ssp"
    out = subprocess.run(
        [str(COSIM_BIN), "export-ssp", str(system), "-o", str(ssp)], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    return ssp


@pytest.mark.parametrize("name", ["jacobi", "gauss_seidel", "iterative"])
def test_exported_ssd_validates_against_the_ssp_schema(name, tmp_path):
    import fmpy.ssp
    from lxml import etree

    schema_dir = pathlib.Path(fmpy.ssp.__file__).parent / "schema"
    schema = etree.XMLSchema(file=str(schema_dir / "SystemStructureDescription.xsd"))
    with zipfile.ZipFile(export(tmp_path, name)) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ok = schema.validate(root)
    assert ok, "\n".join(f"line {e.line}: {e.message}" for e in schema.error_log)
    # The schema must be able to refuse: a connector kind it does not know.
    bad = etree.fromstring(etree.tostring(root).replace(b'kind="input"', b'kind="entrance"', 1))
    assert not schema.validate(bad)


def test_fmpy_ssp_cannot_run_the_exported_system(tmp_path):
    from fmpy.ssp.simulation import simulate_ssp

    with pytest.raises(UnboundLocalError):
        simulate_ssp(str(export(tmp_path, "jacobi")), stop_time=STEPS * H, step_size=H)
