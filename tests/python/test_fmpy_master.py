"""A Gauss–Seidel master written with FMPy's FMU2Slave runs the coupled wind–vehicle–track–bridge
system of examples/high_pier_8ms_80kmh.json (8 m/s wind, 80 km/h, irregular track) for 0.5 s and
must reproduce cosim's Gauss–Seidel run to 1e-10 relative, column by column.

The Python master re-implements cosim's semantics (orchestrator/src/master/) independently:
- instances in alphabetical order; one stacked coupling vector, one entry per connection (the
  connections fully expanded, read from cosim's sidecar and checked against an expansion of the
  JSON patterns done here);
- initialization: parameters after fmi2Instantiate, fmi2SetupExperiment(t0, stop) and
  fmi2EnterInitializationMode on every FMU, the initial coupling x = G(x) resolved by rounds of
  set-inputs/read-outputs accelerated by block-scaled IQN-ILS (the same method as cosim's, here
  with numpy, converged to ‖x̃ − x‖ ≤ 1e-13 ‖x̃‖ per sending–receiving pair of FMUs, and cosim
  told the same through `master.iteration.relative_tolerance`), fmi2ExitInitializationMode,
  and the first exchange at t0 (first row);
- a Gauss–Seidel step from tₙ = t0 + n·h: in the order wind → vehicle → track → bridge each FMU
  gets, for each of its inputs, the source's output of this step if the source already stepped,
  else the value exchanged at tₙ (zero-order hold, `"inputs": "constant"`), then fmi2DoStep(tₙ, h)
  and its outputs are read; the row at tₙ₊₁ holds the outputs after the sweep.

Env: FMU_DIR (packaged FMUs), COSIM_BIN (release `cosim`, default target/release/cosim)."""
import csv
import json
import pathlib
import re
import time

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

from conftest import ROOT, cosim_run, fmu_path

EXAMPLE = ROOT / "examples" / "high_pier_8ms_80kmh.json"
ORDER = ["wind", "vehicle", "track", "bridge"]
# docs/coupling.md and docs/vehicle.md: explicit exchange of the stiff wheel–rail contact needs
# h ≲ 1e-4 s to stay bounded; at 1e-4 s the wheel loads alternate step to step by up to 9 kN
# and the alternation does not decay over 0.5 s, at 5e-5 s it stays below 3.2 kN.
STEP, STOP = 5e-5, 0.5
RECORD = [
    "vehicle.body.x",
    "vehicle.body.ay",
    "vehicle.body.az",
    "vehicle.contact[*].L.P",
    "vehicle.contact[*].R.P",
    "vehicle.contact[*].L.Q",
    "vehicle.contact[*].R.Q",
    "track.wheel[*].L.z",
    "track.wheel[*].R.y",
    "track.fastener[20].Fz",
    "track.fastener[20].Fy",
    "track.fastener[20].Mx",
    "bridge.span[*].mid.uz",
    "bridge.span[*].mid.uy",
    "bridge.pier[*].top.uy",
    "wind.car.Fy",
    "wind.car.Mx",
    "wind.girder[5].Fy",
    "wind.pier[2].node[3].Fy",
]
# Initial coupling: cosim's defaults (docs/cosim.md §2) — IQN-ILS, one window, first ω = 1,
# QR2 filter 1e-6, a = 0, ρ = 1e-10, at most units + 1 + 100 rounds.
INIT_RHO, INIT_FILTER, INIT_MAX = 1e-13, 1e-6, 100


def gauss_seidel_system():
    system = json.loads(EXAMPLE.read_text())
    for name, spec in system["fmus"].items():
        spec["path"] = str(pathlib.Path(fmu_path(name)).resolve())
    system["master"] = {
        "algorithm": "gauss-seidel", "step": STEP, "stop": STOP, "inputs": "constant", "order": ORDER,
        "iteration": {"relative_tolerance": INIT_RHO},
    }
    system["output"] = {"path": "gs.csv", "every": 1, "variables": RECORD}
    return system


def run_cosim(system, tmp_path):
    path = tmp_path / "gs.json"
    path.write_text(json.dumps(system, indent=2))
    t0 = time.perf_counter()
    cosim_run(path)
    wall = time.perf_counter() - t0
    with open(tmp_path / "gs.csv") as f:
        rows = list(csv.reader(f))
    sidecar = json.loads((tmp_path / "gs.csv.json").read_text())
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]]), sidecar, wall


def split(full):
    """`inst.var` → (inst, var): the variable name is everything after the first dot."""
    inst, var = full.split(".", 1)
    return inst, var


def expand(pattern, names):
    """The variables of `names` that `pattern` matches, `[*]` standing for any index, with their
    index tuples."""
    rx = re.compile("^" + re.escape(pattern).replace(r"\[\*\]", r"\[(\d+)\]") + "$")
    out = {}
    for n in names:
        m = rx.match(n)
        if m:
            out[tuple(int(g) for g in m.groups())] = n
    return out


def expand_connections(system, variables):
    """The JSON connection patterns expanded over the FMUs' variable lists: every index tuple
    present on both sides."""
    pairs = set()
    for c in system["connections"]:
        (fi, fv), (ti, tv) = split(c["from"]), split(c["to"])
        src, dst = expand(fv, variables[fi]), expand(tv, variables[ti])
        assert src.keys() == dst.keys(), c
        pairs |= {(f"{fi}.{src[k]}", f"{ti}.{dst[k]}") for k in src}
    return pairs


class Unit:
    """One FMU driven through FMPy's FMU2Slave, with preallocated ctypes buffers for its
    coupling inputs and the outputs it is read for."""

    def __init__(self, name, spec):
        md = read_model_description(spec["path"])
        self.name = name
        self.var = {v.name: v for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(spec["path"]),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate()
        for pname, value in spec.get("parameters", {}).items():
            v = self.var[pname]
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.slave.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [bool(value)])
            else:
                self.slave.setString([v.valueReference], [str(value)])
        self.in_conn, self.in_vr, self.out_names = [], [], []

    def out_index(self, var):
        if var not in self.out_names:
            self.out_names.append(var)
        return self.out_names.index(var)

    def bind(self):
        def buffers(names):
            vr = (fmi2ValueReference * len(names))(*[self.var[n].valueReference for n in names])
            val = (fmi2Real * len(names))()
            return vr, val, np.ctypeslib.as_array(val)

        self.in_vr_c, self.in_c, self.in_np = buffers(self.in_vr)
        self.out_vr_c, self.out_c, self.out_np = buffers(self.out_names)
        self.in_conn = np.array(self.in_conn, dtype=int)

    def set_inputs(self, values):
        if len(self.in_vr):
            self.in_np[:] = values
            self.slave.fmi2SetReal(self.slave.component, self.in_vr_c, len(self.in_vr), self.in_c)

    def read_outputs(self):
        if self.out_names:
            self.slave.fmi2GetReal(self.slave.component, self.out_vr_c, len(self.out_names), self.out_c)
            assert np.all(np.isfinite(self.out_np)), self.name


class BlockScaledIqnIls:
    """IQN-ILS over one window (Degroote et al. 2009) on the block-scaled coupling vector:
    columns V = Δr, W = Δx̃ of successive rounds, newest first, α = argmin ‖V α + r‖ by modified
    Gram–Schmidt with the QR2 filter, x ← x̃ + W α; the first round is a plain one (ω = 1). Each
    block is divided by the norm of its first x̃ (preCICE's value preconditioner), so that the
    least squares weighs relative residuals."""

    def __init__(self, blocks, filter_, omega=1.0):
        self.blocks, self.filter, self.omega = blocks, filter_, omega
        self.cols, self.last = [], None

    def next(self, k, x, xt):
        if k == 0:
            self.scale = np.ones_like(x)
            for b in self.blocks:
                for s in (np.linalg.norm(xt[b]), np.linalg.norm(x[b]), 1.0):
                    if s > 0 and np.isfinite(s):
                        self.scale[b] = s
                        break
        sx, sxt = x / self.scale, xt / self.scale
        r = sxt - sx
        if k > 0 and self.last is not None:
            self.cols.append((r - self.last[0], sxt - self.last[1]))
        self.last = (r, sxt)
        q, rmat, kept = [], [], []
        for ci, (v, _) in enumerate(reversed(self.cols)):
            n0 = np.linalg.norm(v)
            if n0 == 0:
                continue
            u, coeffs = v.copy(), []
            for qj in q:
                c = qj @ u
                u -= c * qj
                coeffs.append(c)
            n = np.linalg.norm(u)
            if n < self.filter * n0:
                continue
            q.append(u / n)
            rmat.append(coeffs + [n])
            kept.append(len(self.cols) - 1 - ci)
        if not q:
            return (sx + self.omega * r) * self.scale
        b = np.array([-(qj @ r) for qj in q])
        alpha = np.zeros(len(q))
        for i in reversed(range(len(q))):
            alpha[i] = (b[i] - sum(rmat[j][i] * alpha[j] for j in range(i + 1, len(q)))) / rmat[i][i]
        new = sxt.copy()
        for a, ci in zip(alpha, kept):
            new += a * self.cols[ci][1]
        return new * self.scale


def fmpy_gauss_seidel(system, connections, record, start_inputs=None):
    """The Python master; returns (time, recorded values) rows, the initialization rounds, the
    final largest relative block residual and the recorded outputs at t0 of its own initial
    coupling. With `start_inputs` (one value per connection) it sets those before leaving
    initialization mode and steps from there."""
    names = sorted(system["fmus"])
    units = {n: Unit(n, system["fmus"][n]) for n in names}
    src = []
    for ci, (f, t) in enumerate(connections):
        (fi, fv), (ti, tv) = split(f), split(t)
        src.append((fi, units[fi].out_index(fv)))
        units[ti].in_conn.append(ci)
        units[ti].in_vr.append(tv)
    rec = [(i, units[i].out_index(v)) for i, v in map(split, record)]
    for u in units.values():
        u.bind()
    nc = len(connections)
    # Per source unit: the connections it feeds and the positions of their values in its outputs.
    by_src = {
        n: (np.array([c for c, (i, _) in enumerate(src) if i == n], dtype=int), np.array([p for i, p in src if i == n], dtype=int))
        for n in names
    }
    # Per (receiving unit, source unit): where in the receiver's inputs, and where in the source's outputs.
    feeds = {}
    for d in names:
        conn = units[d].in_conn
        for s_ in names:
            sel = np.array([j for j, c in enumerate(conn) if src[c][0] == s_], dtype=int)
            if len(sel):
                feeds[d, s_] = (sel, np.array([src[conn[j]][1] for j in sel], dtype=int))

    def gather():
        out = np.empty(nc)
        for n, (cs, ps) in by_src.items():
            out[cs] = units[n].out_np[ps]
        return out

    def read_all():
        for n in names:
            units[n].read_outputs()

    h, stop = system["master"]["step"], system["master"]["stop"]
    for n in names:
        units[n].slave.setupExperiment(startTime=0.0, stopTime=stop)
        units[n].slave.enterInitializationMode()
    receivers = [n for n in names if len(units[n].in_vr)]
    # One block per (sending, receiving) pair of FMUs, as cosim (docs/cosim.md §2): per
    # receiving FMU only, the track's block lumps wheel loads (N) with deck displacements (m),
    # and the limit is met on the loads while the displacements are still 1e-2 off.
    blocks = []
    for n in receivers:
        for s_ in names:
            b = [c for c in units[n].in_conn if src[c][0] == s_]
            if b:
                blocks.append(b)
    accel = BlockScaledIqnIls(blocks, INIT_FILTER)
    read_all()
    x, rounds, k = gather(), 1, 0
    while True:
        for n in receivers:
            units[n].set_inputs(x[units[n].in_conn])
        read_all()
        xt = gather()
        rounds += 1
        res = [(np.linalg.norm(xt[b] - x[b]), np.linalg.norm(xt[b])) for b in accel.blocks]
        rel = max(r / xn if xn > 0 else r for r, xn in res)
        if all(r <= INIT_RHO * xn for r, xn in res):
            break
        assert rounds < len(names) + 1 + INIT_MAX, f"initial coupling: {rel:e} after {rounds} rounds"
        x = accel.next(k, x, xt)
        k += 1
    own_t0 = [units[i].out_np[p] for i, p in rec]
    if start_inputs is not None:
        # Step from exactly cosim's initial state: its last-set initialization inputs.
        for n in receivers:
            units[n].set_inputs(np.asarray(start_inputs)[units[n].in_conn])
        read_all()
    for n in names:
        units[n].slave.exitInitializationMode()
    read_all()
    cur = gather()
    rows = [[0.0] + [units[i].out_np[p] for i, p in rec]]
    steps = int(round(stop / h))
    for step in range(steps):
        t = step * h
        stepped = set()
        for n in ORDER:
            u = units[n]
            vals = cur[u.in_conn]
            for s_ in stepped:
                if (n, s_) in feeds:
                    sel, pos = feeds[n, s_]
                    vals[sel] = units[s_].out_np[pos]
            u.set_inputs(vals)
            u.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h, noSetFMUStatePriorToCurrentPoint=False)
            u.read_outputs()
            stepped.add(n)
        cur = gather()
        rows.append([(step + 1) * h] + [units[i].out_np[p] for i, p in rec])
    for u in units.values():
        u.slave.terminate()
        u.slave.freeInstance()
    return np.array(rows), rounds, rel, np.array(own_t0)


def test_fmpy_gauss_seidel_master_matches_cosim(tmp_path):
    system = gauss_seidel_system()
    header, ours, sidecar, cosim_wall = run_cosim(system, tmp_path)
    assert sidecar["statistics"]["order"] == ORDER
    connections = [(c["from"], c["to"]) for c in sidecar["connections"]]
    variables = {n: [v.name for v in read_model_description(s["path"]).modelVariables] for n, s in system["fmus"].items()}
    assert set(connections) == expand_connections(system, variables)
    assert len(connections) == len(set(connections)) > 1000

    t0 = time.perf_counter()
    # The Python master resolves the initial coupling on its own (checked against cosim's at t0),
    # then steps from cosim's initial state (the sidecar's initial_inputs): the initial coupling
    # is an ill-conditioned fixed point (stiff track–bridge statics) solved to ρ = 1e-13 by two
    # different codes, and the explicit wheel–rail exchange amplifies the last digits of its
    # solution ~100-fold; stepping from the same state compares the stepping alone.
    start = sidecar["initial_inputs"]
    assert len(start) == len(connections)
    ref, rounds, rel, own_t0 = fmpy_gauss_seidel(system, connections, header[1:], start)
    py_wall = time.perf_counter() - t0
    assert ref.shape == ours.shape
    np.testing.assert_array_equal(ref[:, 0], ours[:, 0])
    scale = np.maximum(1.0, np.abs(ours).max(axis=0))
    own = np.abs(own_t0 - ours[0, 1:]) / scale[1:]
    diff = np.abs(ref - ours).max(axis=0)
    worst = int(np.argmax(diff / scale))
    print(
        f"\ncosim {cosim_wall:.1f} s ({sidecar['statistics']['init_rounds']} init rounds), FMPy master "
        f"{py_wall:.1f} s ({rounds} init rounds, residual {rel:.1e}); its own initial state vs cosim's "
        f"{own.max():.3e}; largest difference stepping {diff[worst]:.3e} in {header[worst]} (scale {scale[worst]:.3e})"
    )
    # Its own initialization reaches cosim's initial state to the limit of the fixed point.
    assert own.max() < 1e-10, (header[1 + int(np.argmax(own))], own.max())
    bad = [(header[j], diff[j], scale[j]) for j in range(1, len(header)) if diff[j] > 1e-10 * scale[j]]
    assert not bad, bad
    # The comparison is not vacuous: the wind loads the car and the bridge, the wheel loads vary.
    col = {h: ours[:, j] for j, h in enumerate(header)}
    # (the car's front is just entering the wind zone: 0.59 kN of side force on A_ref = 10 m²)
    assert np.abs(col["wind.car.Fy"]).max() > 200.0
    assert np.ptp(col["vehicle.contact[1].L.P"]) > 1e3
    assert np.abs(col["bridge.span[2].mid.uy"]).max() > 1e-4
