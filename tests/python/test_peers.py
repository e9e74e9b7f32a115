"""Our FMUs in the other FMI tools: fmu-manipulation-toolbox's checker, and the co-simulation
masters libcosim (libcosimpy, DNV's) and ecos (ecospy, NTNU's).

- every packaged FMU of ours passes `fmutool -check` (FMI 2.0 conformity and semantic checks);
- each one alone, with its default parameters and its inputs at their start values, steps
  100 times in libcosim and in ecos with every Real output equal to cosim's within 1e-10 of the
  output's scale (the same binary does the same arithmetic, so the values should be equal
  bit for bit; the bound only admits a different summation order in a host);
- the two-mass Jacobi system (examples/two_mass/jacobi.json with constant inputs, which is what
  both peers' fixed-step algorithms do) equals both peers within 1e-12.

ecospy's shared library needs libtbb.so.12 from the `tbb` wheel, which the venv installs into
its own lib folder: it is loaded first (RTLD_GLOBAL), which is what LD_LIBRARY_PATH would do.
The wheel's bundled `ecos`/`proxyfmu` programs are not used here (models are loaded in process).
"""

import csv
import ctypes
import json
import pathlib
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import FMU_DIR, ROOT, cosim_run, fmu_path

OURS = ["oscillator", "wind", "vehicle", "track", "bridge", "rigid_deck"]
H = 5e-4
STEPS = 100


def load_tbb():
    lib = pathlib.Path(sys.prefix) / "lib" / "libtbb.so.12"
    if not lib.exists():
        pytest.fail(f"{lib} is missing: the venv must install the `tbb` wheel (requirements.txt)")
    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)


def real_outputs(path):
    """(name, valueReference) of every Real output of the FMU at `path`, in XML order."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = []
    for v in root.iter("ScalarVariable"):
        if v.get("causality") == "output" and v.find("Real") is not None:
            out.append((v.get("name"), int(v.get("valueReference"))))
    return out


def cosim_rows(tmp_path, fmus, connections, names, inputs="constant"):
    """cosim's Jacobi run of `fmus` for STEPS steps of H: the rows after each step (not t = 0),
    columns `names`."""
    system = {
        "fmus": fmus,
        "connections": connections,
        "master": {"algorithm": "jacobi", "step": H, "stop": STEPS * H, "inputs": inputs},
        "output": {"path": "run.csv", "variables": names},
    }
    path = tmp_path / "system.json"
    path.write_text(json.dumps(system, indent=2))
    cosim_run(path)
    with open(tmp_path / "run.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time"] + names
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    assert len(data) == STEPS + 1, len(data)
    np.testing.assert_allclose(data[1:, 0], H * np.arange(1, STEPS + 1), rtol=0, atol=1e-12)
    return data[1:, 1:]


def ecos_rows(models, connections, params, names):
    """ecos (fixed-step Jacobi): `models` {instance: path}, `connections` [(from, to)] as
    "inst.var", `params` {"inst.var": value}; values of `names` after each of STEPS steps."""
    load_tbb()
    from ecospy import EcosSimulation, EcosSimulationStructure

    ecos = lambda n: n.replace(".", "::", 1)  # noqa: E731 - ecos names are "instance::variable"
    rows = []
    with EcosSimulationStructure() as ss:
        for inst, path in models.items():
            ss.add_model(inst, path)
        for a, b in connections:
            ss.make_real_connection(ecos(a), ecos(b))
        if params:
            ss.add_parameter_set("p", {ecos(k): v for k, v in params.items()})
        with EcosSimulation(structure=ss, step_size=H) as sim:
            sim.init(parameter_set="p") if params else sim.init()
            for _ in range(STEPS):
                sim.step()
                rows.append([sim.get_real(ecos(n)) for n in names])
    return np.array(rows)


def libcosim_rows(models, connections, params, names):
    """libcosim (fixed-step Jacobi), same arguments as ecos_rows."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    index, vrs = {}, {}
    for inst, path in models.items():
        index[inst] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=inst))
        vrs[inst] = {v.name.decode(): v.reference for v in ex.slave_variables(index[inst])}

    def split(n):
        inst, var = n.split(".", 1)
        return index[inst], vrs[inst][var]

    for a, b in connections:
        ex.connect_real_variables(*split(a), *split(b))
    for k, v in params.items():
        ex.real_initial_value(*split(k), v)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    rows = []
    by_unit = {}
    for n in names:
        i, vr = split(n)
        by_unit.setdefault(i, []).append(vr)
    for _ in range(STEPS):
        ex.step()
        values = {i: dict(zip(v, obs.last_real_values(i, v))) for i, v in by_unit.items()}
        rows.append([values[split(n)[0]][split(n)[1]] for n in names])
    return np.array(rows)


@pytest.mark.parametrize("name", OURS)
def test_fmutool_check_passes(name):
    path = fmu_path(name)
    tool = pathlib.Path(sys.executable).parent / "fmutool"
    r = subprocess.run([str(tool), "-input", path, "-check"], capture_output=True, text=True)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "seems to be compliant with FMI-2.0" in out, out
    assert "No semantic error" in out, out


def assert_same(ours, theirs, names, tol, peer):
    assert ours.shape == theirs.shape, (ours.shape, theirs.shape)
    scale = np.maximum(1.0, np.abs(ours).max(axis=0))
    err = np.abs(ours - theirs) / scale
    worst = int(np.argmax(err.max(axis=0)))
    print(f"{peer}: largest difference {err.max():.1e} of the output's scale ({len(names)} outputs)")
    assert err.max() <= tol, (
        f"{peer}: {names[worst]} differs by {err[:, worst].max():.3e} of its scale {scale[worst]:.3e}"
    )


@pytest.mark.parametrize("peer", ["ecos", "libcosim"])
@pytest.mark.parametrize("name", OURS)
def test_each_fmu_alone_equals_cosim(name, peer, tmp_path):
    path = str(pathlib.Path(fmu_path(name)).resolve())
    outs = real_outputs(path)
    assert outs, f"{name} has no Real output"
    names = [f"u.{n}" for n, _ in outs]
    ours = cosim_rows(tmp_path, {"u": {"path": path}}, [], names)
    run = ecos_rows if peer == "ecos" else libcosim_rows
    theirs = run({"u": path}, [], {}, names)
    assert_same(ours, theirs, names, 1e-10, peer)
    # Not a trivial comparison where the model moves on its own (the car and the oscillator
    # under gravity or initial displacement, the wind field): some output changes.
    if name in ("oscillator", "wind", "vehicle"):
        assert np.ptp(ours, axis=0).max() > 0, f"{name}: every output constant"


TWO_MASS = ROOT / "examples" / "two_mass" / "jacobi.json"


@pytest.mark.parametrize("peer", ["ecos", "libcosim"])
def test_two_mass_jacobi_equals_cosim(peer, tmp_path):
    spec = json.loads(TWO_MASS.read_text())
    osc = str(pathlib.Path(fmu_path("oscillator")).resolve())
    fmus = {k: {"path": osc, "parameters": v["parameters"]} for k, v in spec["fmus"].items()}
    conns = [(c["from"], c["to"]) for c in spec["connections"]]
    names = ["A.x", "A.v", "B.x", "B.v", "A.F_c"]
    ours = cosim_rows(tmp_path, fmus, spec["connections"], names)
    params = {f"{k}.{p}": float(v) for k, f in spec["fmus"].items() for p, v in f["parameters"].items()}
    run = ecos_rows if peer == "ecos" else libcosim_rows
    theirs = run({k: osc for k in fmus}, conns, params, names)
    assert_same(ours, theirs, names, 1e-12, peer)
    assert np.abs(ours[:, 2]).max() > 1e-3, "B must move"
