"""Shared fixtures: where the packaged FMUs are (FMU_DIR, set by `cargo xtask test`)."""
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
FMU_DIR = pathlib.Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))
COSIM_BIN = pathlib.Path(os.environ.get("COSIM_BIN", ROOT / "target" / "release" / "cosim"))


def fmu_path(name):
    p = FMU_DIR / f"{name}.fmu"
    if not p.exists():
        pytest.fail(f"{p} is missing: run `cargo xtask package` (or `cargo xtask test`)")
    return str(p)


@pytest.fixture
def oscillator():
    return fmu_path("oscillator")


def build_pythonfmu(script, out, name, *flags):
    """Builds `script` with pythonfmu into the folder `out` (extra `flags`, e.g.
    "--handle-state"); returns the path of `out/<name>.fmu`."""
    r = subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out), *flags],
        capture_output=True,
        text=True,
        cwd=out,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    fmu = pathlib.Path(out) / f"{name}.fmu"
    assert fmu.exists()
    return str(fmu)


def fmpy_slave(path, name):
    """An instantiated FMPy FMU2Slave of the FMU at `path` named `name`, and its value
    references by variable name."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(path)
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}


def cosim_run(system_file):
    """`cosim run -q SYSTEM_FILE` (the release binary, env COSIM_BIN); fails the test with cosim's
    message if the run fails, else returns the finished process (its stderr has cosim's notes)."""
    if not COSIM_BIN.exists():
        pytest.fail(f"{COSIM_BIN} is missing: build it with `cargo build --release -p cosim`")
    env = dict(os.environ)
    # The embedded interpreter of pythonfmu FMUs is found through this Python (docs/cosim.md §6).
    env.setdefault("COSIM_PYTHON", sys.executable)
    out = subprocess.run([str(COSIM_BIN), "run", "-q", str(system_file)], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    return out
