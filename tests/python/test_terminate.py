"""An FMU that ends the simulation itself, as the Modelica Reference FMU "Stair" does: its
fmi2DoStep returns fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) is true (FMI 2.0 CS
§4.2.3). Written with pythonfmu, whose fmi2DoStep does exactly that when the Python `do_step`
returns False (and reports the step's start as fmi2LastSuccessfulTime). cosim must end the run
there with exit status 0, every row up to the end in the CSV and no error in the sidecar
(orchestrator/tests/import.rs checks the same with a C FMU, also ending within a step)."""
import csv
import json
import textwrap

from conftest import build_pythonfmu, cosim_run

STAIR = textwrap.dedent(
    '''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


    class stair(Fmi2Slave):
        """counter = steps taken; the simulation ends at t = end (the step after it is refused)."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.counter = 0
            self.end = 1.0
            self.register_variable(
                Integer("counter", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)
            )
            self.register_variable(
                Real("end", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )

        def do_step(self, current_time, step_size):
            if current_time >= self.end - 1e-9:
                # False: fmi2Discard, with fmi2Terminated true and nothing advanced.
                return False
            self.counter += 1
            return True
    '''
)


def test_an_fmu_that_ends_the_simulation_ends_the_run_with_every_row(tmp_path):
    script = tmp_path / "stair.py"
    script.write_text(STAIR)
    fmu = build_pythonfmu(script, tmp_path, "stair")
    out_csv = tmp_path / "out.csv"
    system = {
        "fmus": {"s": {"path": fmu, "parameters": {"end": 1.0}}},
        "connections": [],
        "master": {"algorithm": "jacobi", "step": 0.1, "stop": 2.0},
        "output": {"path": str(out_csv), "variables": ["s.counter"]},
    }
    spec = tmp_path / "system.json"
    spec.write_text(json.dumps(system))
    run = cosim_run(spec)
    assert "s ended the simulation at t = 1 s (fmi2Terminated)" in run.stderr, run.stderr
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    # Every step up to the end, none after it: t = 0, 0.1, …, 1.0 with counter = steps taken.
    assert len(rows) == 11, rows
    for k, row in enumerate(rows):
        assert abs(float(row["time"]) - 0.1 * k) < 1e-12, (k, row)
        assert float(row["s.counter"]) == k, (k, row)
    side = json.loads((tmp_path / "out.csv.json").read_text())
    assert side["error"] is None
    assert side["rows"] == 11
    assert side["statistics"]["ended_by"]["instance"] == "s"
    assert side["statistics"]["ended_by"]["time"] == 1.0
