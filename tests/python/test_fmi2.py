"""FMPy cross-checks of the fmi2 export layer, through the oscillator FMU and every FMU we ship."""
import math
import shutil
import tempfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import FMU_DIR, fmu_path

# generationTool of the FMUs written by fmus/fmi2 (xtask's packager).
OURS = "fmi2-rs"


def all_fmus():
    """Every FMU built by this project's fmi2 layer in FMU_DIR (a user's own FMUs there, e.g.
    the pythonfmu moving load of examples/moving_load/, are not ours to check)."""
    fmus = [p for p in sorted(FMU_DIR.glob("*.fmu")) if read_model_description(str(p)).generationTool.startswith(OURS)]
    assert fmus, f"no FMUs in {FMU_DIR}"
    return fmus


@pytest.mark.parametrize("path", all_fmus(), ids=lambda p: p.stem)
def test_fmpy_validate_finds_no_problem(path):
    problems = validate_fmu(str(path))
    assert problems == [], problems


@pytest.mark.parametrize("path", all_fmus(), ids=lambda p: p.stem)
def test_model_description_is_structured_and_capable(path):
    md = read_model_description(str(path))
    assert md.fmiVersion == "2.0"
    assert md.variableNamingConvention == "structured"
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    # Every output is listed in ModelStructure/Outputs.
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs


def damped_free(t, m, k, c, x0, v0):
    wn = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - z * z)
    e = np.exp(-z * wn * t)
    x = e * (x0 * np.cos(wd * t) + (v0 + z * wn * x0) / wd * np.sin(wd * t))
    return x


def test_simulate_fmu_matches_closed_form_damped_vibration(oscillator):
    p = dict(m=2.0, k=50.0, c=0.4, x0=0.1, v0=0.3)
    r = simulate_fmu(oscillator, stop_time=10.0, output_interval=1e-2, start_values=p, output=["x"])
    exact = damped_free(r["time"], **p)
    err = np.max(np.abs(r["x"] - exact)) / np.max(np.abs(exact))
    assert err < 1e-9, err


def open_slave(path, name):
    md = read_model_description(path)
    d = tempfile.mkdtemp()
    extract(path, d)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vrs, d


def ready(path, name, **params):
    fmu, vr, d = open_slave(path, name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if params:
        fmu.setReal([vr[k] for k in params], list(params.values()))
    fmu.exitInitializationMode()
    return fmu, vr, d


def close(fmu, d):
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


def test_illegal_sequences_return_errors_and_the_process_lives_on(oscillator):
    fmu, vr, d = open_slave(oscillator, "illegal")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException) as e:
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert e.value.status == 3  # fmi2Error
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.getReal([12345])
    with pytest.raises(FMICallException):
        fmu.setReal([vr["x"]], [1.0])
    with pytest.raises(FMICallException):
        fmu.setReal([vr["m"]], [3.0])  # fixed parameter after initialization
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.1)  # gap
    # Still alive and consistent: the right communication point works.
    fmu.doStep(currentCommunicationPoint=0.1, communicationStepSize=0.1)
    x = fmu.getReal([vr["x"]])[0]
    assert abs(x - damped_free(np.array(0.2), 1.0, 1.0, 0.1, 1.0, 0.0)) < 1e-12
    fmu.terminate()
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.2, communicationStepSize=0.1)
    fmu.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


def trajectory(fmu, vr, t0, n, h):
    xs = []
    for i in range(n):
        fmu.setReal([vr["F"]], [math.sin(t0 + i * h)])
        fmu.doStep(currentCommunicationPoint=t0 + i * h, communicationStepSize=h)
        xs.append(tuple(fmu.getReal([vr["x"], vr["v"], vr["a"]])))
    return xs


def test_fmu_state_and_serialization_reproduce_the_trajectory_exactly(oscillator):
    h = 0.01
    a, vr, da = ready(oscillator, "A", k=4.0, c=0.2)
    trajectory(a, vr, 0.0, 50, h)
    state = a.getFMUState()
    first = trajectory(a, vr, 0.5, 50, h)
    a.setFMUState(state)
    assert trajectory(a, vr, 0.5, 50, h) == first
    blob = a.serializeFMUState(state)
    b, _, db = ready(oscillator, "B")  # other parameters: the state carries them
    state_b = b.deserializeFMUState(blob)
    b.setFMUState(state_b)
    assert trajectory(b, vr, 0.5, 50, h) == first
    a.freeFMUState(state)
    b.freeFMUState(state_b)
    close(a, da)
    close(b, db)


def test_linear_inputs_with_derivatives_are_integrated_exactly(oscillator):
    # m x'' + k x = F0 + F1 t from rest at x0: x = F(t)/k + (x0 - F0/k) cos wt - F1/(k w) sin wt.
    m, k, x0, F0, F1 = 1.5, 6.0, 0.2, 1.0, 0.7
    fmu, vr, d = ready(oscillator, "ramp", m=m, k=k, c=0.0, x0=x0, v0=0.0)
    w = math.sqrt(k / m)
    h = 0.25
    worst = 0.0
    for i in range(40):
        t = i * h
        fmu.setReal([vr["F"]], [F0 + F1 * t])
        fmu.setRealInputDerivatives([vr["F"]], [1], [F1])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        te = t + h
        exact = (F0 + F1 * te) / k + (x0 - F0 / k) * math.cos(w * te) - F1 / (k * w) * math.sin(w * te)
        worst = max(worst, abs(fmu.getReal([vr["x"]])[0] - exact))
    assert worst < 1e-12, worst
    close(fmu, d)


def test_coupling_force_output(oscillator):
    fmu, vr, d = ready(oscillator, "coupling", k_c=3.0, c_c=0.5, x0=0.4, v0=-0.2)
    fmu.setReal([vr["x_other"], vr["v_other"]], [0.1, 0.3])
    # F_c depends directly on the inputs (feedthrough), at the current state.
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    x, v, fc = fmu.getReal([vr["x"], vr["v"], vr["F_c"]])
    assert abs(fc - (3.0 * (x - 0.1) + 0.5 * (v - 0.3))) < 1e-12
    close(fmu, d)
