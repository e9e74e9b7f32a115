"""Cross-checks of the `cosim` master against FMPy: a one-FMU system equals fmpy.simulate_fmu at
the same step, and a pythonfmu-built FMU coupled with our oscillator equals the same
Gauss-Seidel loop written with FMPy's FMU2Slave.

Env: FMU_DIR (packaged FMUs), COSIM_BIN (release `cosim`, default target/release/cosim)."""
import csv
import json
import textwrap

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import ROOT, build_pythonfmu, cosim_run, fmpy_slave, fmu_path


OSC = {"m": 1.0, "k": 10.0, "c": 0.1, "x0": 1.0, "v0": 0.0}

LAG_SCRIPT = textwrap.dedent(
    '''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class Lag(Fmi2Slave):
        """First-order lag y' = (u - y) / tau (explicit Euler per step), feedback force F = -g y."""

        author = "cosim tests"
        description = "first-order lag feedback"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.tau = 0.2
            self.g = 5.0
            self.u = 0.0
            self.y = 0.0
            self.F = 0.0
            for name, causality in [("tau", Fmi2Causality.parameter), ("g", Fmi2Causality.parameter)]:
                self.register_variable(Real(name, causality=causality, variability=Fmi2Variability.tunable))
            self.register_variable(Real("u", causality=Fmi2Causality.input))
            self.register_variable(Real("y", causality=Fmi2Causality.output))
            self.register_variable(Real("F", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            self.y += step_size * (self.u - self.y) / self.tau
            self.F = -self.g * self.y
            return True
    '''
)


def run_cosim(system, tmp_path):
    path = tmp_path / "system.json"
    path.write_text(json.dumps(system, indent=2))
    cosim_run(path)
    with open(tmp_path / system["output"]["path"]) as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    return header, data


def test_one_fmu_system_equals_fmpy_simulate_fmu(tmp_path):
    osc = fmu_path("oscillator")
    h, stop = 1e-3, 2.0
    system = {
        "fmus": {"osc": {"path": osc, "parameters": OSC}},
        "master": {"algorithm": "jacobi", "step": h, "stop": stop},
        "output": {"path": "one.csv", "variables": ["osc.x", "osc.v", "osc.a"]},
    }
    header, ours = run_cosim(system, tmp_path)
    assert header == ["time", "osc.x", "osc.v", "osc.a"]
    ref = simulate_fmu(
        osc,
        start_time=0.0,
        stop_time=stop,
        step_size=h,
        output_interval=h,
        start_values=OSC,
        output=["x", "v", "a"],
        fmi_type="CoSimulation",
    )
    assert len(ref) == len(ours), (len(ref), len(ours))
    np.testing.assert_allclose(ours[:, 0], ref["time"], rtol=0, atol=1e-12)
    for j, name in enumerate(["x", "v", "a"], start=1):
        np.testing.assert_allclose(ours[:, j], ref[name], rtol=0, atol=1e-12, err_msg=name)
    # Not a trivial comparison: the oscillator has moved through several periods.
    assert ours[:, 1].min() < -0.5


def build_lag_fmu(tmp_path):
    script = tmp_path / "lag.py"
    script.write_text(LAG_SCRIPT)
    return build_pythonfmu(script, tmp_path, "Lag")


def fmpy_gauss_seidel(osc_path, lag_path, h, n_steps, lag_params):
    """The same Gauss-Seidel master as cosim's (osc first with the lag's previous force, then the
    lag with the oscillator's new position), written with FMPy."""
    units = {}
    for name, path in [("osc", osc_path), ("lag", lag_path)]:
        units[name] = fmpy_slave(path, name)
    osc, ov = units["osc"]
    lag, lv = units["lag"]
    osc.setReal([ov[k] for k in OSC], list(OSC.values()))
    lag.setReal([lv[k] for k in lag_params], list(lag_params.values()))
    for s, _ in units.values():
        s.setupExperiment(startTime=0.0, stopTime=n_steps * h)
        s.enterInitializationMode()
    for _ in range(3):
        x = osc.getReal([ov["x"]])[0]
        F = lag.getReal([lv["F"]])[0]
        lag.setReal([lv["u"]], [x])
        osc.setReal([ov["F"]], [F])
    for s, _ in units.values():
        s.exitInitializationMode()
    x = osc.getReal([ov["x"]])[0]
    F = lag.getReal([lv["F"]])[0]
    rows = [(0.0, x, lag.getReal([lv["y"]])[0], F)]
    for n in range(n_steps):
        t = n * h
        osc.setReal([ov["F"]], [F])
        osc.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        x = osc.getReal([ov["x"]])[0]
        lag.setReal([lv["u"]], [x])
        lag.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        y, F = lag.getReal([lv["y"], lv["F"]])
        rows.append(((n + 1) * h, x, y, F))
    for s, _ in units.values():
        s.terminate()
        s.freeInstance()
    return np.array(rows)


def test_pythonfmu_fmu_coupled_with_the_oscillator_equals_fmpy(tmp_path):
    osc = fmu_path("oscillator")
    lag = build_lag_fmu(tmp_path)
    h, n_steps = 0.01, 200
    lag_params = {"tau": 0.2, "g": 5.0}
    system = {
        "fmus": {
            "osc": {"path": osc, "parameters": OSC},
            "lag": {"path": lag, "parameters": lag_params},
        },
        "connections": [{"from": "osc.x", "to": "lag.u"}, {"from": "lag.F", "to": "osc.F"}],
        "master": {"algorithm": "gauss-seidel", "step": h, "stop": n_steps * h, "order": ["osc", "lag"]},
        "output": {"path": "pair.csv", "variables": ["osc.x", "lag.y", "lag.F"]},
    }
    header, ours = run_cosim(system, tmp_path)
    assert header == ["time", "osc.x", "lag.y", "lag.F"]
    ref = fmpy_gauss_seidel(osc, lag, h, n_steps, lag_params)
    assert ours.shape == ref.shape
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)
    # The feedback acts: the lag's force is far from zero and changes the oscillator's motion.
    assert np.abs(ours[:, 3]).max() > 1.0


def test_example_systems_follow_the_json_schema():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "docs" / "system.schema.json").read_text())
    # sweep.json there is a sweep of these systems (docs/sweeps.md), not a system.
    examples = sorted(
        p for p in (ROOT / "examples" / "two_mass").glob("*.json") if p.name != "sweep.json"
    )
    assert len(examples) >= 3
    for p in examples:
        jsonschema.validate(json.loads(p.read_text()), schema)
    bad = json.loads(examples[0].read_text())
    bad["master"]["algorithm"] = "newton"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)
