"""The vehicle FMU swapped for a moving load written with pythonfmu (examples/moving_load/), run by
cosim on examples/moving_load_80kmh.json with the other FMUs and the connections unchanged.

Exact answers checked: the load's defaults against the vehicle FMU at rest; its kinematics in the
run; the track alone passing the loads to a rigid deck (force balance); on the viaduct, the span-1
mid-span deflection with the four axles centred against the static beam formula, and its whole
history against Frýba's modal series for constant forces moving over a simply supported beam.

Env: FMU_DIR (packaged FMUs), COSIM_BIN (release `cosim`, default target/release/cosim)."""
import csv
import json
import pathlib

import numpy as np
import pytest

from conftest import ROOT, build_pythonfmu, cosim_run, fmpy_slave, fmu_path

EXAMPLE = ROOT / "examples" / "moving_load_80kmh.json"
SCRIPT = ROOT / "examples" / "moving_load" / "moving_load.py"

# b-type car (docs/vehicle.md, fmus/vehicle/src/params.rs): body 35.8 t, two frames 2.56 t, four
# wheelsets 1.42 t, g = 9.81; bogie centres ±6.3 m, wheelbase ±1.15 m (paper Table 3).
WEIGHT = (35_800.0 + 2 * 2_560.0 + 4 * 1_420.0) * 9.81
P = WEIGHT / 8.0
OFFSETS = np.array([6.3 + 1.15, 6.3 - 1.15, -6.3 + 1.15, -6.3 - 1.15])
# Bridge defaults (docs/bridge.md §2): span 30 m (layout), girder E I = 3.45e10 Pa × 2.09 m⁴,
# 18 400 kg/m, 2 % modal damping; pier E A = 3.25e10 Pa × 7.60 m², 50 m high. The rails
# (2 × 60.64 kg/m, docs/track.md) ride on the deck through stiff pads and add their mass.
L, EI, MASS, ZETA = 30.0, 34.5e9 * 2.09, 18_400.0 + 2 * 60.64, 0.02
PIER_EA, PIER_H = 3.25e10 * 7.60, 50.0


@pytest.fixture(scope="module")
def moving_load(tmp_path_factory):
    """examples/moving_load/moving_load.py built with pythonfmu (state handling on, which cosim's
    iterative algorithm needs)."""
    return build_pythonfmu(SCRIPT, tmp_path_factory.mktemp("moving_load"), "moving_load", "--handle-state")


def example_system(moving_load):
    """The example with absolute FMU paths and the moving load built for this test."""
    system = json.loads(EXAMPLE.read_text())
    for name, spec in system["fmus"].items():
        spec["path"] = moving_load if name == "vehicle" else str(pathlib.Path(fmu_path(pathlib.Path(spec["path"]).stem)).resolve())
    return system


def run_cosim(system, tmp_path, name):
    path = tmp_path / f"{name}.json"
    system["output"]["path"] = f"{name}.csv"
    path.write_text(json.dumps(system, indent=2))
    cosim_run(path)
    with open(tmp_path / f"{name}.csv") as f:
        rows = list(csv.reader(f))
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return {h: data[:, j] for j, h in enumerate(rows[0])}


def columns(res, prefix, suffix):
    return np.array([v for k, v in res.items() if k.startswith(prefix) and k.endswith(suffix)]).T


def at_rest(path, name, params):
    """Outputs of a vehicle-like FMU after initialization at t = 0 (inputs at their start values:
    smooth, rigid rails, no wind)."""
    s, vr = fmpy_slave(path, name)
    s.setReal([vr[k] for k in params], list(params.values()))
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    names = [f"wheelset[{k}].x" for k in range(1, 5)] + ["body.x", "body.v"]
    names += [f"contact[{k}].{s_}.{q}" for k in range(1, 5) for s_ in "LR" for q in "PQe"]
    out = dict(zip(names, s.getReal([vr[n] for n in names])))
    s.terminate()
    s.freeInstance()
    return out


def test_moving_load_defaults_are_the_vehicle_at_rest(moving_load):
    params = {"speed": 22.222222, "x0": -20.0}
    ml = at_rest(moving_load, "ml", params)
    car = at_rest(fmu_path("vehicle"), "car", params)
    # Wheel loads: the weight shared by eight wheels (the real car's differ by ≤ 1.4 N front/rear).
    assert ml["contact[1].L.P"] == pytest.approx(P, rel=1e-15)
    car_p = [car[f"contact[{k}].{s}.P"] for k in range(1, 5) for s in "LR"]
    assert sum(car_p) == pytest.approx(WEIGHT, rel=1e-6)
    assert max(abs(p - P) for p in car_p) < 2.0
    for k in range(1, 5):
        for s, sign in (("L", 1.0), ("R", -1.0)):
            # The contact offset of the centred wheelset, outside each rail's centreline.
            assert ml[f"contact[{k}].{s}.e"] == pytest.approx(car[f"contact[{k}].{s}.e"], rel=1e-12)
            assert sign * ml[f"contact[{k}].{s}.e"] > 0
            assert ml[f"contact[{k}].{s}.P"] == P and ml[f"contact[{k}].{s}.Q"] == 0.0
        # Axle positions: the car's nominal geometry (its dynamic x at rest is ~1e-5 m).
        assert ml[f"wheelset[{k}].x"] == pytest.approx(-20.0 + OFFSETS[k - 1], abs=1e-12)
        assert abs(ml[f"wheelset[{k}].x"] - car[f"wheelset[{k}].x"]) < 1e-4
    assert ml["body.x"] == car["body.x"] == -20.0
    assert ml["body.v"] == car["body.v"]


def test_track_alone_passes_the_moving_loads_to_a_rigid_deck(moving_load, tmp_path):
    """Only the moving load and the track, deck inputs unconnected (a rigid deck): the fastener
    forces on the deck balance the eight wheel loads (Q = 0 and ±e: no net Fy, Mx) once every
    axle is more than 5 rail decay lengths (1/β ≈ 0.7 m) inside the deck."""
    system = example_system(moving_load)
    system["fmus"] = {k: v for k, v in system["fmus"].items() if k in ("vehicle", "track")}
    system["fmus"]["vehicle"]["parameters"]["x0"] = 30.0
    system["connections"] = [
        c for c in system["connections"] if {c["from"].split(".")[0], c["to"].split(".")[0]} == {"vehicle", "track"}
    ]
    system["master"] = {"algorithm": "gauss-seidel", "step": 5e-4, "stop": 0.3, "order": ["vehicle", "track"]}
    system["output"]["variables"] = ["vehicle.body.x", "track.fastener[*].Fz", "track.fastener[*].Fy", "track.fastener[*].Mx"]
    res = run_cosim(system, tmp_path, "track_alone")
    fz = columns(res, "track.fastener[", ".Fz").sum(axis=1)
    fy = columns(res, "track.fastener[", ".Fy").sum(axis=1)
    mx = columns(res, "track.fastener[", ".Mx").sum(axis=1)
    # Statically at t = 0 and on average over the 0.3 s that follow (the start transient of a
    # load set moving from rest-equilibrium rings the rails by a few 1e-5).
    print(f"\nrigid deck: sum Fz / W at t0 {-fz[0] / WEIGHT:.8f}, mean {-fz.mean() / WEIGHT:.8f}, "
          f"largest deviation {np.abs(fz / WEIGHT + 1).max():.2e}; |Fy| {np.abs(fy).max():.2e} N, |Mx| {np.abs(mx).max():.2e} N m")
    assert fz[0] == pytest.approx(-WEIGHT, rel=1e-5)
    assert fz.mean() == pytest.approx(-WEIGHT, rel=1e-5)
    assert np.abs(fz / WEIGHT + 1).max() < 1e-4
    assert np.abs(fy).max() < 1e-6 * WEIGHT
    assert np.abs(mx).max() < 1e-6 * WEIGHT


def fryba_series(t, x0, speed, axle, modes=(1, 3, 5, 7, 9, 11, 13), dt=2e-5):
    """Mid-span deflection (m, positive down) of a simply supported Euler–Bernoulli beam (L, E I,
    mass per length, modal damping ζ as above) under constant forces `axle` at x0 + V t + OFFSETS
    while they are on it: modal superposition with φₙ = sin(nπx/L) (odd n: the even ones vanish
    at mid-span), each modal equation integrated exactly for a force held over dt (evaluated at
    the interval's middle)."""
    n = np.array(modes, float)
    w = (n * np.pi / L) ** 2 * np.sqrt(EI / MASS)
    wd = w * np.sqrt(1 - ZETA**2)
    a, c, s = np.exp(-ZETA * w * dt), np.cos(wd * dt), np.sin(wd * dt)
    a11, a12 = a * (c + ZETA * w / wd * s), a * s / wd
    a21, a22 = -a * w**2 / wd * s, a * (c - ZETA * w / wd * s)
    b1, b2 = (1 - a11) / w**2, -a21 / w**2
    grid = np.arange(0.0, t.max() + dt, dt)
    q, v = np.zeros_like(w), np.zeros_like(w)
    mid = np.sin(n * np.pi / 2)
    out = np.empty(len(grid))
    for i, tg in enumerate(grid):
        out[i] = q @ mid
        x = x0 + speed * (tg + dt / 2) + OFFSETS
        x = x[(x >= 0) & (x <= L)]
        f = 2 * axle / (MASS * L) * np.sin(np.outer(n, x) * np.pi / L).sum(axis=1)
        q, v = a11 * q + a12 * v + b1 * f, a21 * q + a22 * v + b2 * f
    return np.interp(t, grid, out)


def test_moving_load_over_the_viaduct(moving_load, tmp_path):
    system = example_system(moving_load)
    speed = system["fmus"]["vehicle"]["parameters"]["speed"]
    x0 = system["fmus"]["vehicle"]["parameters"]["x0"]
    # Car centre from x0 = −20 m to 15 m (centred on span 1) at 1.575 s, to 45 m (centred on
    # span 2) at 2.925 s.
    system["master"]["stop"] = 2.95
    system["output"]["every"] = 1
    system["output"]["variables"] += ["track.fastener[*].Fz"]
    res = run_cosim(system, tmp_path, "viaduct")
    t, x = res["time"], res["vehicle.body.x"]

    # The load moves as its parameters say through cosim's iterative steps and state restores.
    np.testing.assert_allclose(x, x0 + speed * t, rtol=0, atol=1e-9)
    for k in range(1, 5):
        np.testing.assert_allclose(res[f"vehicle.wheelset[{k}].x"], x + OFFSETS[k - 1], rtol=0, atol=1e-9)
        assert np.all(res[f"vehicle.contact[{k}].L.P"] == P)

    # Static mid-span deflection of a simply supported span under the four axle loads 2P at
    # b = 7.55, 9.85, 9.85, 7.55 m from the supports: Σ 2P b (3L² − 4b²) / (48 E I).
    axle = 2 * P
    b = 15.0 - np.abs(OFFSETS)
    static = float(np.sum(axle * b * (3 * L**2 - 4 * b**2) / (48 * EI)))
    uz = -res["bridge.span[1].mid.uz"]
    i = int(np.argmax(x >= 15.0))
    ratio = uz[i] / static
    print(f"\nspan 1 centred (t = {t[i]:.4f} s): {uz[i]:.6e} m, static beam {static:.6e} m, ratio {ratio:.4f}")
    # α = V / (2 f₁ L) = 0.107 (f₁ = 3.455 Hz of the ideal span): the dynamic part at mid-span is
    # below 1 + α for one force (Frýba: DAF 1.097 at α = 0.1), here measured 0.989 at the
    # centred instant (the free vibration is in its downward half-cycle earlier, 1.018 at 1.45 s).
    assert 0.95 < ratio < 1.12

    # The whole passage over span 1 against the exact series for the ideal span, plus the
    # quasi-static shortening of the two 50 m piers under the span's reactions (each end sinks by
    # R H / E A; mid-span by the mean, (loads on the span)/2 · H / E A = 1.7 % of `static`).
    # What remains is the viaduct's own difference from the ideal beam — bearings below the
    # girder centroid and pier flexibility (f₁ 3.383 vs 3.455 Hz), track mass and rail spreading
    # — measured 0.69 % of `static`; an axle load, speed or E I off by 2 % exceeds 1.5 %.
    on = (t > 0.5) & (t <= t[i])
    series = fryba_series(t[on], x0, speed, axle)
    xs = x0 + speed * t[on, None] + OFFSETS
    piers = axle * ((xs >= 0) & (xs <= L)).sum(axis=1) / 2 * PIER_H / PIER_EA
    dev = np.abs(uz[on] - (series + piers)).max() / static
    print(f"passage over span 1: largest deviation from series + piers {dev:.4%} of static")
    assert dev < 0.015

    # Force balance with every axle ≥ 5 m inside span 2: the track's fastener forces on the deck
    # carry the eight wheel loads, time-averaged over the window (the rails' inertia averages
    # out), measured 99.70 %. The remainder reaches the rigid approach through the rails'
    # continuity over the bridge ends, which the bridge's lateral and torsional motion offsets
    # from the ground (the same window over span 1, next to the joint, gives 99.08 %; the track
    # on a rigid deck balances to 1e-6, test above).
    fz = columns(res, "track.fastener[", ".Fz").sum(axis=1)
    win = (x - 7.45 >= 35.0) & (x + 7.45 <= 55.0)
    assert win.sum() > 200
    share = -fz[win].mean() / WEIGHT
    print(f"span 2 window: deck carries {share:.5f} of the weight")
    assert 0.995 < share < 1.0 + 1e-4


def test_moving_load_starting_on_the_bridge(moving_load, tmp_path):
    """Loads standing on span 1 at t = 0: the initialization must settle the track on the
    deflected deck. The moving load's P does not depend on the rails, so the wheel loads
    settle in one round while the deck displacements the track receives need more; a
    convergence test that lumps the track's inputs (N with m) stops with the deck still
    undeflected, and the rails then fall onto it (fastener forces swing to ≈ 10× the weight)."""
    system = example_system(moving_load)
    system["fmus"]["vehicle"]["parameters"]["x0"] = 15.0
    system["master"]["stop"] = 0.05
    system["output"]["every"] = 1
    system["output"]["variables"] += ["track.fastener[*].Fz"]
    res = run_cosim(system, tmp_path, "loaded_start")
    axle = 2 * P
    b = 15.0 - np.abs(OFFSETS)
    static = float(np.sum(axle * b * (3 * L**2 - 4 * b**2) / (48 * EI)))
    uz0 = -res["bridge.span[1].mid.uz"][0]
    # Static beam on rigid supports, +1.7 % for the 50 m piers' shortening (as above).
    assert 0.98 < uz0 / static < 1.04, (uz0, static)
    # The deck carries the weight from the start and keeps carrying it: Σ fastener Fz stays
    # within 2 % of 8P over the first 50 ms (the track's own 400 Hz start ring is 0.5 %).
    total = -columns(res, "track.fastener[", ".Fz").sum(axis=1)
    assert np.max(np.abs(total - 8 * P)) < 0.02 * 8 * P, (total.min(), total.max())
