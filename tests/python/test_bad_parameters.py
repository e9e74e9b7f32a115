"""Every Real and Integer parameter of every packaged FMU, set through FMPy to values no model
should take (NaN, ±inf, the negated start value, 0, 1e30) and to the ends of its declared range
(modelDescription.xml min/max) and just past them.

For each value: a value outside the declared range (or non-finite) must be refused at
fmi2ExitInitializationMode with an error-status log message that names the parameter; a value
inside it must either be accepted, with every Real output finite after a few steps, or be
refused by a check that involves several parameters, again naming it.

Cost: refusals are cheap, since the layer checks the ranges before the model builds anything,
so every out-of-range value of every parameter is tried. An accepted value costs a full
initialization (the wind's field, the bridge's modes, the vehicle's equilibrium), so in-range
values are tried for a fixed sample of the parameters (every SAMPLE-th of each FMU; all of
them with BAD_PARAMETERS_ALL=1), the wind with a short field period (`duration`, see FAST)
unless duration is under test, and not at the ends of the few ranges where the model is slow
by design (COSTLY). Measured on the shared 2-core machine (load ~14): 36 s as sampled, 970 s
with BAD_PARAMETERS_ALL=1 (track 679 s, bridge 175 s, vehicle 90 s, wind 19 s).
"""

import os

import math
import re
from ctypes import byref

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    calloc,
    free,
)
from fmpy.logging import addLoggerProxy

from conftest import fmu_path

FMUS = ["oscillator", "bridge", "wind", "track", "vehicle", "rigid_deck"]

# Set before the value under test (unless it is the one under test): cheap accepted runs.
FAST = {"wind": {"duration": 2.0}}

# Range ends not run, because the model is slow there by design (a long or fine field, a fine
# mesh, many modes); their refusal just past the end is still tested.
COSTLY = {
    "wind": {"duration": "max", "dt": "min", "path.spacing": "min"},
    "bridge": {
        "pier.element_length": "min",
        "girder.element_length": "min",
        "cutoff_frequency": "max",
        "steps_per_period": "max",
    },
    "track": {"modes": "max", "substep": "min", "irregularity.lambda_min": "min"},
    "vehicle": {"max_substep": "min"},
}

# In-range values are tried for every SAMPLE-th parameter (in XML order) of each FMU.
SAMPLE = {"bridge": 4, "wind": 4, "track": 3, "vehicle": 5}
if os.environ.get("BAD_PARAMETERS_ALL"):
    SAMPLE = {}

STEPS = 3
H = 1e-3

_LOG = []


def _logger(_c, _name, status, _cat, msg):
    _LOG.append((status, msg.decode("utf-8", "replace")))


_CB = fmi2CallbackFunctions()
_CB.logger = fmi2CallbackLoggerTYPE(_logger)
_CB.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
_CB.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(_CB))

FMI2_ERROR = 3


class Fmu:
    """One packaged FMU, unpacked once, with its parameters and Real outputs."""

    def __init__(self, name):
        path = fmu_path(name)
        self.name = name
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.params = [
            v
            for v in self.md.modelVariables
            if v.causality == "parameter" and v.type in ("Real", "Integer")
        ]
        self.outputs = [
            v.valueReference
            for v in self.md.modelVariables
            if v.causality == "output" and v.type == "Real"
        ]
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )

    def _set(self, v, x):
        if v.type == "Real":
            self.slave.setReal([v.valueReference], [x])
        else:
            self.slave.setInteger([v.valueReference], [int(x)])

    def run(self, settings):
        """Sets `settings` (name → value, in order), initializes and steps; returns (None,
        outputs) when accepted, or (the error messages, None) when a call failed."""
        _LOG.clear()
        s = self.slave
        s.instantiate(callbacks=_CB, loggingOn=True)
        try:
            s.setupExperiment(startTime=0.0)
            for name, x in settings.items():
                self._set(self.vars[name], x)
            s.enterInitializationMode()
            s.exitInitializationMode()
            for k in range(STEPS):
                s.doStep(k * H, H)
            return None, s.getReal(self.outputs)
        except Exception as e:  # FMPy raises on any status >= fmi2Error
            errors = [m for st, m in _LOG if st >= FMI2_ERROR]
            return errors or [str(e)], None
        finally:
            try:
                s.terminate()
            except Exception:
                pass
            s.fmi2FreeInstance(s.component)


def bounds(v):
    """The declared range of `v` as (lo, hi), None for a missing end."""
    conv = float if v.type == "Real" else int
    lo = conv(v.min) if v.min is not None else None
    hi = conv(v.max) if v.max is not None else None
    return lo, hi


def inside(v, x):
    lo, hi = bounds(v)
    if v.type == "Real" and not math.isfinite(x):
        return False
    return (lo is None or x >= lo) and (hi is None or x <= hi)


def values(fmu, v):
    """The values tried for parameter `v`, each with whether the range accepts it."""
    start = float(v.start) if v.type == "Real" else int(v.start)
    lo, hi = bounds(v)
    costly = COSTLY.get(fmu.name, {}).get(v.name)
    if v.type == "Real":
        out = [math.nan, math.inf, -math.inf, -abs(start) if start != 0 else -1.0, 0.0, 1e30]
        if lo is not None:
            out.append(math.nextafter(lo, -math.inf))
            if costly != "min":
                out.append(lo)
        if hi is not None:
            out.append(math.nextafter(hi, math.inf))
            if costly != "max":
                out.append(hi)
    else:
        out = [-1, 0, 2**31 - 1, -(2**31)]
        if lo is not None:
            out += [lo - 1] if lo > -(2**31) else []
            out += [lo] if costly != "min" else []
        if hi is not None:
            out += [hi + 1] if hi < 2**31 - 1 else []
            out += [hi] if costly != "max" else []
    seen = []
    for x in out:
        if x == start or any(x == y or (x != x and y != y) for y in seen):
            continue
        seen.append(x)
    return seen


def names_parameter(messages, name):
    """Whether a message names `name` as `name = value` (the layer's form and the models')."""
    pattern = re.compile(r"(?<![\w.\[\]])" + re.escape(name) + r" = ")
    return any(pattern.search(m) for m in messages)


@pytest.fixture(scope="module", params=FMUS)
def fmu(request):
    return Fmu(request.param)


def test_every_bad_parameter_is_refused_by_name_and_every_accepted_one_gives_finite_outputs(fmu):
    base = dict(FAST.get(fmu.name, {}))
    # The settings alone are accepted: the failures below come from the value under test.
    errors, y = fmu.run(base)
    assert errors is None, errors
    assert all(math.isfinite(x) for x in y)
    problems = []
    accepted = refused = 0
    every = SAMPLE.get(fmu.name, 1)
    for i, v in enumerate(fmu.params):
        for x in values(fmu, v):
            if inside(v, x) and i % every != 0:
                continue
            settings = {k: x0 for k, x0 in base.items() if k != v.name}
            settings[v.name] = x
            errors, y = fmu.run(settings)
            case = f"{fmu.name}.{v.name} = {x!r} (range {bounds(v)})"
            if errors is None:
                accepted += 1
                if not inside(v, x):
                    problems.append(f"{case}: accepted outside the declared range")
                bad = [i for i, out in enumerate(y) if not math.isfinite(out)]
                if bad:
                    problems.append(f"{case}: accepted with {len(bad)} non-finite outputs")
            else:
                refused += 1
                if not names_parameter(errors, v.name):
                    problems.append(f"{case}: refused without naming it: {errors[-1][:200]}")
    assert not problems, "\n".join(problems)
    # Both outcomes occurred, so neither branch above was vacuous.
    if fmu.params:
        assert refused > 0 and accepted > 0, (refused, accepted)
