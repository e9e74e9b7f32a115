"""Integer and Boolean connections between third-party FMUs (pythonfmu), end to end: a system
description connecting an Integer and a Boolean output to inputs of another FMU, run by cosim
with the iterative scheme and linear inputs, records exact integers and booleans and delivers
them the same step (orchestrator/tests/discrete.rs checks every algorithm in-process)."""
import csv
import json
import textwrap

from conftest import build_pythonfmu, cosim_run

COUNTER = textwrap.dedent(
    '''
    from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer

    D = Fmi2Variability.discrete


    class counter(Fmi2Slave):
        """n = steps taken, odd = n is odd."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.n = 0
            self.odd = False
            self.register_variable(Integer("n", causality=Fmi2Causality.output, variability=D))
            self.register_variable(Boolean("odd", causality=Fmi2Causality.output, variability=D))

        def do_step(self, current_time, step_size):
            self.n += 1
            self.odd = self.n % 2 == 1
            return True
    '''
)

RECEIVER = textwrap.dedent(
    '''
    from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

    D = Fmi2Variability.discrete


    class receiver(Fmi2Slave):
        """z = m + b/2 of the inputs seen in the last step."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.m = 0
            self.b = False
            self.z = 0.0
            self.register_variable(Integer("m", causality=Fmi2Causality.input, variability=D))
            self.register_variable(Boolean("b", causality=Fmi2Causality.input, variability=D))
            self.register_variable(Real("z", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            self.z = self.m + (0.5 if self.b else 0.0)
            return True
    '''
)


def test_integer_and_boolean_connections_end_to_end(tmp_path):
    fmus = {}
    for name, code in (("counter", COUNTER), ("receiver", RECEIVER)):
        script = tmp_path / f"{name}.py"
        script.write_text(code)
        fmus[name] = build_pythonfmu(script, tmp_path, name, "--handle-state")
    system = {
        "fmus": {"c": {"path": fmus["counter"]}, "r": {"path": fmus["receiver"]}},
        "connections": [
            {"from": "c.n", "to": "r.m"},
            {"from": "c.odd", "to": "r.b"},
        ],
        "master": {
            "algorithm": "iterative",
            "step": 0.1,
            "stop": 1.0,
            "inputs": "linear",
            "iteration": {"acceleration": "iqn-ils"},
        },
        "output": {"path": str(tmp_path / "out.csv"), "variables": ["c.n", "c.odd", "r.z"]},
    }
    spec = tmp_path / "system.json"
    spec.write_text(json.dumps(system))
    cosim_run(spec)
    with open(tmp_path / "out.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 11
    for k, row in enumerate(rows):
        assert float(row["c.n"]) == k
        assert float(row["c.odd"]) == k % 2
        # The receiver steps after the counter in the same macro step and sees its new outputs
        # (at t = 0 nothing has stepped: z is the start value).
        z = 0.0 if k == 0 else k + (0.5 if k % 2 else 0.0)
        assert float(row["r.z"]) == z, (k, row)
