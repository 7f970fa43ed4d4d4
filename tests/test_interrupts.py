"""Stopping a run when asked, and resuming it from its checkpoint bit for bit.

* the compiled loops' work budget (:mod:`mjbridge.runcontrol`) does not change a result: every
  path gives the same arrays with no budget, the default one and a budget of a few steps, and
  with or without a progress bar;
* SIGINT and SIGTERM sent to a running ``mjbridge simulate`` end it within a few seconds with
  exit code 130 or 143, leave no result and no partial file, and leave a checkpoint from which
  ``--resume`` finishes the run with the uninterrupted run's result, array for array;
* the MuJoCo engine's runs (P groups of every body, individual walkers) pause at samples:
  pausing at every one and checkpointing at every pause changes no array, and a run stopped, or
  resumed in a fresh process from an early checkpoint, ends with the uninterrupted result; so
  do the pendulum walkers on MuJoCo (paused at every step) and the accurate engine's crossing
  (paused at events inside its stretches), stopped and resumed where pausing is new;
* checkpoints are checked when read: another scenario's, another format version, a damaged file
  or a result file is refused in one line (exit 2).

The subprocess runs here are short (the runs last a few seconds and are stopped at once); the
slow ones (``-m slow``) stop the other engines and paths: MuJoCo, walkers crossing a span, a
lateral walker model, ``floquet``, ``damping``, ``critical``, a sweep and ``reproduce``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mjbridge import Scenario, runcontrol
from mjbridge.checkpoint import FORMAT_VERSION, CheckpointError, load
from mjbridge.cli import main
from mjbridge.engines import simulate
from mjbridge.result import Result

CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def pause_once_past(monkeypatch, t_stop: float, saves: list | None = None) -> None:
    """Make the first checkpoint pause at or after ``t_stop`` save and raise KeyboardInterrupt,
    as SIGINT would there (each saved time appended to ``saves``); undo with
    ``monkeypatch.undo()``."""
    from mjbridge import checkpoint

    def stop(self, held, kind, t, wall, arrays):
        if t >= t_stop:
            self.save(kind, t, wall, arrays())
            if saves is not None:
                saves.append(t)
            raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint.Session, "pause_point", stop)


def assert_same(a: Result, b: Result) -> None:
    """Every array, the falls, the end and the counters of two results are identical."""
    for name in Result.member_names():
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
    assert a.falls == b.falls
    assert a.end_time == b.end_time
    counts = ("rk4_steps", "event_substeps", "midstance_events", "footsteps")
    assert {k: a.stats.get(k) for k in counts} == {k: b.stats.get(k) for k in counts}


def heavy(n: float, **updates) -> Scenario:
    """A deck as heavy as n / 100 walkers on the paper's deck: the crowd is coupled to it but
    below the onset (nobody falls), so a run lasts its whole duration."""
    b = Scenario().surface.bridge
    s = n / 100.0
    crowd = {} if "walkers.ramp" in updates else {"crowd.pedestrians": n}
    return Scenario().with_updates({"surface.bridge.mass": b.mass * s,
                                    "surface.bridge.damping": b.damping * s,
                                    "surface.bridge.stiffness": b.stiffness * s,
                                    **crowd, **updates})


# --------------------------------------------------------------------------- the work budget
BUDGET_CASES = {
    "groups on the bridge": heavy(40, **{"crowd.groups": 8, "run.duration": 30.0}),
    "groups on a treadmill": Scenario().with_updates(
        {"surface.kind": "treadmill", "crowd.pedestrians": 4, "crowd.groups": 4,
         "run.duration": 20.0,
         "surface.treadmill.amplitude": 0.02}),
    "groups placed on a span": Scenario().with_updates(
        {"surface.kind": "span", "crowd.pedestrians": 8, "crowd.groups": 8,
         "run.duration": 20.0}),
    "individual walkers arriving": heavy(40, **{"walkers.ramp": [4, 4, 6.0],
                                               "run.duration": 30.0}),
    "walkers crossing a span": Scenario().with_updates(
        {"surface.kind": "span", "walkers.ramp": [3, 3, 8.0], "run.duration": 24.0}),
    "lateral model hof": heavy(40, **{"walker.model": "hof", "run.duration": 30.0}),
    "lateral model phase on a span": Scenario().with_updates(
        {"walker.model": "phase", "surface.kind": "span", "crowd.pedestrians": 20,
         "run.duration": 30.0}),
}


@pytest.mark.parametrize("case", list(BUDGET_CASES))
def test_results_do_not_depend_on_the_work_budget(case, monkeypatch):
    """No budget (one call to the end), the default and a budget of a step or two of the crowd
    (hundreds of returns): the same result, array for array."""
    sc = BUDGET_CASES[case]
    monkeypatch.setattr(runcontrol, "WORK_BUDGET", 0)
    whole = simulate(sc)
    monkeypatch.setattr(runcontrol, "WORK_BUDGET", 20)
    tiny = simulate(sc)
    monkeypatch.undo()
    default = simulate(sc, progress=True)
    assert whole.end_time == pytest.approx(sc.run.duration)  # the runs went to the end
    assert_same(whole, tiny)
    assert_same(whole, default)


def test_accurate_results_do_not_depend_on_where_it_pauses(monkeypatch):
    """The accurate engine pauses at events (mjbridge.analytic.accurate.PAUSE_S): pausing at
    every event, never, or at the default gives the same result, array for array; pausing at
    every event makes a return per event."""
    from mjbridge.analytic import accurate

    sc = heavy(40, **{"crowd.groups": 4, "run.duration": 8.0, "run.engine": "accurate"})
    calls = []
    advance = accurate.advance_accurate

    def counted(*args, **kwargs):
        calls.append(kwargs.get("pause_after"))
        return advance(*args, **kwargs)

    monkeypatch.setattr(accurate, "advance_accurate", counted)
    monkeypatch.setattr(accurate, "PAUSE_S", 0.0)
    every = simulate(sc)
    assert len(calls) > every.stats["footsteps"]  # a return after each event
    monkeypatch.setattr(accurate, "PAUSE_S", math.inf)
    calls.clear()
    never = simulate(sc)
    assert len(calls) == 1
    monkeypatch.undo()
    assert_same(every, never)
    assert_same(every, simulate(sc, progress=True))


def test_the_budget_makes_returns(monkeypatch):
    """The check above can fail: with a small budget the compiled loop returns many times, at
    pause points where the grid and the flow are rebuilt exactly (a pause at any step end
    would restart the grid there and change the rounding)."""
    from mjbridge.analytic import fast

    calls = []
    advance = fast.advance

    def counted(*args):
        calls.append(args[-1])
        return advance(*args)

    monkeypatch.setattr(fast, "advance", counted)
    monkeypatch.setattr(runcontrol, "WORK_BUDGET", 20)
    simulate(BUDGET_CASES["groups on the bridge"])
    assert len(calls) > 100  # 3000 grid steps of 8 bipeds, 20 units a call: a pause every 3


# --------------------------------------------------------------------------- subprocess runs
def _env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parent.parent)
    return env


def cli(tmp_path: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mjbridge.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=_env(tmp_path))


def interrupt(tmp_path: Path, args: list[str], sig: int, *, ready: Path | None = None,
              after: float = 0.0, limit: float = 120.0) -> tuple[int, float, str]:
    """Start ``mjbridge ARGS``, wait until ``ready`` exists (the run's first checkpoint: its
    loop is running) and ``after`` seconds more, send ``sig``; returns ``(exit code, seconds
    from the signal to the exit, stderr)``."""
    proc = subprocess.Popen([sys.executable, "-m", "mjbridge.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=_env(tmp_path),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        start = time.monotonic()
        while ready is not None and not ready.exists():
            if proc.poll() is not None or time.monotonic() - start > limit:
                raise AssertionError(f"the run ended or hung before its first checkpoint: "
                                     f"{proc.stderr.read()[-2000:]}")
            time.sleep(0.02)
        time.sleep(after)
        assert proc.poll() is None, "the run ended before the signal: make it longer"
        sent = time.monotonic()
        proc.send_signal(sig)
        proc.wait(timeout=60)
        latency = time.monotonic() - sent
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, latency, err


def no_partial_files(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if ".part" in p.name or p.name.startswith(".")]


def stop_and_resume(tmp_path: Path, args: list[str], sig: int, reference: Scenario) -> None:
    """Stop ``simulate ARGS`` with ``sig`` once it has saved a checkpoint; check the exit, the
    files and the latency, then resume it and compare with the uninterrupted run."""
    ck, out = tmp_path / "run.ckpt.npz", tmp_path / "run.npz"
    base = ["simulate", *args, "--no-progress", "--checkpoint", str(ck)]
    code, latency, err = interrupt(tmp_path, [*base, "--checkpoint-every", "0.3", "--out",
                                              str(out)], sig, ready=ck, after=0.4)
    assert code == CODES[sig], err[-2000:]
    assert latency < 5.0
    assert "Traceback" not in err
    assert not out.exists()  # no result of a run that did not finish
    assert no_partial_files(tmp_path) == []
    stopped_at = load(ck, _kind(args), reference).t
    assert 0.0 < stopped_at < reference.run.duration
    resumed = cli(tmp_path, *base, "--resume", str(ck), "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert_same(Result.load(out), simulate(reference))


def _kind(args: list[str]) -> str:
    if "mujoco" in args:
        if "--walker" in args:
            return "mujoco-lateral"
        return "mujoco-individual" if "--ramp" in args else "mujoco-crowd"
    if "--walker" in args:
        return "analytic-deck"
    if "--span" in args and "--ramp" in args:
        return "accurate-crossing" if "accurate" in args else "analytic-crossing"
    if "accurate" in args:
        return "accurate-crowd"
    return "analytic-individual" if "--individual" in args or "--ramp" in args \
        else "analytic-crowd"


HEAVY = ["--scenario", str(Path(__file__).resolve().parent.parent / "examples"
                           / "heavy_deck.toml")]


@pytest.mark.parametrize("sig,groups", [(signal.SIGINT, 16), (signal.SIGTERM, 40)])
def test_stopped_group_run_resumes_bit_for_bit(tmp_path, sig, groups):
    """P groups on a heavy deck, a few seconds of work, on the exact coupling (16 groups) and on
    the deferred one (40 groups, mjbridge.analytic.engine.DEFERRED_FROM): stopped, then
    resumed."""
    args = [*HEAVY, "--pedestrians", "400", "--groups", str(groups), "--duration", "6000"]
    stop_and_resume(tmp_path, args, sig, heavy_scenario(args))


def test_stopped_individual_run_resumes_bit_for_bit(tmp_path):
    """Individual walkers arriving (a ramp): stopped by SIGTERM, then resumed."""
    args = [*HEAVY, "--ramp", "100,2,100", "--duration", "1500"]
    stop_and_resume(tmp_path, args, signal.SIGTERM, heavy_scenario(args))


@pytest.mark.parametrize("sig,args,coupling", [
    (signal.SIGINT, ["--walker", "hof", "--ramp", "30,1,100", "--duration", "1000"],
     "deferred"),
    (signal.SIGTERM, ["--walker", "phase", "--pedestrians", "400", "--groups", "8",
                      "--duration", "3000"], "exact"),
    (signal.SIGTERM, ["--walker", "hof-timing", "--pedestrians", "40", "--groups", "40",
                      "--duration", "1500"], "deferred"),
], ids=["hof ramp", "phase groups", "hof-timing groups"])
def test_stopped_lateral_run_resumes_bit_for_bit(tmp_path, sig, args, coupling):
    """The lateral models' deck integrator (mjbridge.analytic.deck): hof's individual walkers
    arriving (30, one more every 100 time units: 39 walkers, the deferred coupling), phase
    oscillators (8 groups: the exact handling) and hof-timing's 40 groups (deferred), on a
    heavy deck: stopped, then resumed."""
    args = [*HEAVY, *args]
    sc = heavy_scenario(args)
    stop_and_resume(tmp_path, args, sig, sc)
    assert simulate(sc).stats["coupling"] == coupling


def test_stopped_accurate_run_resumes_bit_for_bit(tmp_path):
    """The accurate engine (solve_ivp, paused at events): stopped by SIGINT, then resumed."""
    args = [*HEAVY, "--engine", "accurate", "--pedestrians", "40", "--groups", "4",
            "--duration", "150"]
    stop_and_resume(tmp_path, args, signal.SIGINT, heavy_scenario(args))


@pytest.mark.parametrize("sig,args", [
    (signal.SIGINT, ["--ramp", "10,1,40", "--duration", "800"]),
    (signal.SIGTERM, ["--ramp", "32,4,40", "--duration", "500"]),
], ids=["exact coupling", "deferred coupling"])
def test_stopped_crossing_run_resumes_bit_for_bit(tmp_path, sig, args):
    """Walkers crossing the north span (mjbridge.analytic.crossing), arriving on a ramp, on the
    exact coupling (29 walkers) and on the deferred one (80 walkers, 32 and more:
    mjbridge.analytic.couplings.DEFERRED_FROM): stopped, then resumed. The schedule, the
    walkers who crossed and the modes carry over the pause."""
    args = ["--span", "millennium-north", *args]
    sc = heavy_scenario(args)
    stop_and_resume(tmp_path, args, sig, sc)
    assert simulate(sc).stats["coupling"] == ("exact" if sig == signal.SIGINT else "deferred")


@pytest.mark.parametrize("args", [["--ramp", "10,1,40", "--duration", "800"],
                                  ["--ramp", "32,4,40", "--duration", "500"]],
                         ids=["exact coupling", "deferred coupling"])
def test_a_crossing_stopped_after_crossings_and_a_fall_resumes_bit_for_bit(
        tmp_path, monkeypatch, args):
    """The crossing stopped later than the runs above are (at t = 400: after the first walkers
    crossed at t = 270 and walker 12 fell, at t = 364.4 on the exact coupling and 178.9 on the
    deferred one): the checkpoint holds them, and the resumed run equals the uninterrupted
    one."""
    from mjbridge import checkpoint

    sc = heavy_scenario(["--span", "millennium-north", *args])
    ck = tmp_path / "c.npz"

    pause_once_past(monkeypatch, 400.0)
    with checkpoint.session(sc, ck, math.inf, None), pytest.raises(KeyboardInterrupt):
        simulate(sc)
    monkeypatch.undo()
    saved = load(ck, "analytic-crossing", sc)
    assert 400.0 <= saved.t < 410.0
    with checkpoint.session(sc, None, math.inf, ck):
        resumed = simulate(sc)
    whole = simulate(sc)
    assert_same(resumed, whole)
    for key in ("crossed", "departed", "coupling"):
        assert resumed.stats[key] == whole.stats[key]
    crossed = [w for w, t in whole.stats["crossed"] if t <= saved.t]
    assert crossed and saved.arrays["crossed"][:, 0].tolist() == crossed
    fell = [f.biped for f in whole.falls if f.time < saved.t]
    assert fell == [12] and saved.arrays["fall_biped"].tolist() == fell


ACCURATE_CROSSING = ["--span", "millennium-north", "--engine", "accurate", "--ramp"]


def test_stopped_accurate_crossing_resumes_bit_for_bit(tmp_path):
    """Walkers crossing the north span on the accurate engine (paused inside its stretches):
    stopped by SIGTERM, then resumed."""
    args = [*ACCURATE_CROSSING, "3,1,4", "--duration", "40"]
    stop_and_resume(tmp_path, args, signal.SIGTERM, heavy_scenario(args))


def test_accurate_crossing_does_not_depend_on_where_it_pauses(monkeypatch, tmp_path):
    """The accurate engine's crossing pauses inside its stretches (at events,
    mjbridge.analytic.accurate.PAUSE_S): pausing at every event and never give the same result,
    array for array, and so does a run stopped inside a stretch (its end and the walkers'
    extra work kept) or between two, and resumed."""
    from mjbridge.analytic import accurate

    sc = heavy_scenario([*ACCURATE_CROSSING, "2,1,2", "--duration", "6"])
    monkeypatch.setattr(accurate, "PAUSE_S", math.inf)
    never = simulate(sc)
    monkeypatch.setattr(accurate, "PAUSE_S", 0.0)
    statuses = []
    advance = accurate.advance_accurate

    def counted(*args, **kwargs):
        out = advance(*args, **kwargs)
        statuses.append(out[0])
        return out

    monkeypatch.setattr(accurate, "advance_accurate", counted)
    every = simulate(sc)
    assert statuses.count(accurate.core.ST_PAUSED) > never.stats["footsteps"]
    assert_same(every, never)
    for t_stop, within in ((1.0, True), (4.0, False)):  # (stretches end at t = 2, 4)
        ck = tmp_path / f"{t_stop}.npz"
        saved = stopped_at(monkeypatch, sc, ck, "accurate-crossing", t_stop)
        assert math.isnan(saved.arrays["stretch"][0]) != within
        assert (saved.arrays["deck_extra_work"].shape[0] > 0) == within
        assert_same(resumed_from(sc, ck), never)


MUJOCO_GROUPS = ["--engine", "mujoco", "--pedestrians", "40", "--groups", "4"]


def test_stopped_mujoco_run_resumes_bit_for_bit(tmp_path):
    """P groups on the MuJoCo engine (paused at samples, mjbridge.mujoco.engine.PAUSE_S):
    stopped by SIGTERM, then resumed in a fresh process (whose compiled model starts as
    built, so every model array the run writes must come from the checkpoint)."""
    args = [*MUJOCO_GROUPS, "--duration", "150"]
    stop_and_resume(tmp_path, args, signal.SIGTERM, heavy_scenario(args))


_SIGNAL_IN_CALLBACK = """
import signal, sys
from mjbridge.mujoco import body_pelvis
calls = [0]
servo = body_pelvis.PelvisRuntime.servo_forces
def counted(self):
    calls[0] += 1
    if calls[0] == 200:
        signal.raise_signal(signal.SIGTERM)
    servo(self)
body_pelvis.PelvisRuntime.servo_forces = counted
from mjbridge.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_signal_inside_a_body_callback_ends_the_run_with_its_exit_code(tmp_path):
    """The pelvis and jointed bodies' servos run in MuJoCo's passive-force callback, where a
    signal's exception would be MuJoCo's fatal error (exit code 1): SIGTERM raised inside it
    ends the run with 143 all the same, and no result."""
    out = tmp_path / "r.npz"
    proc = subprocess.run([sys.executable, "-c", _SIGNAL_IN_CALLBACK, "simulate",
                           *MUJOCO_GROUPS, "--body", "pelvis", "--duration", "20",
                           "--no-progress", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env=_env(tmp_path))
    assert proc.returncode == 143, proc.stderr[-2000:]
    assert "Python exception" not in proc.stderr and not out.exists()


@pytest.mark.slow
def test_stopped_jointed_run_resumes_bit_for_bit(tmp_path):
    """The jointed body's P groups on the MuJoCo engine: stopped by SIGINT, then resumed in a
    fresh process (slow: each process first shoots the body's nominal gait, about 10 s; the
    default tests pause it at every sample and check its runtime's declared state)."""
    args = [*MUJOCO_GROUPS, "--body", "jointed", "--duration", "60"]
    stop_and_resume(tmp_path, args, signal.SIGINT, heavy_scenario(args))


@pytest.mark.parametrize("body", ["point-mass", "legs", "pelvis", "jointed"])
def test_mujoco_results_do_not_depend_on_where_they_pause(body, monkeypatch, tmp_path):
    """A MuJoCo run paused at every sample and checkpointed at every pause
    (``--checkpoint-every 1e-9``), and one never paused: the same result, array for array;
    the first made a return per sample."""
    from mjbridge.mujoco import engine

    args = [*MUJOCO_GROUPS, "--body", body, "--duration", "4" if body != "point-mass" else "20"]
    sc = heavy_scenario(args)
    monkeypatch.setattr(engine, "PAUSE_S", math.inf)
    never = simulate(sc)
    monkeypatch.setattr(engine, "PAUSE_S", 0.0)
    calls = []
    advance = engine.Runner.advance

    def counted(self, *a, **kw):
        calls.append(kw.get("pause"))
        return advance(self, *a, **kw)

    monkeypatch.setattr(engine.Runner, "advance", counted)
    out, ck = tmp_path / "r.npz", tmp_path / "c.npz"
    assert main(["simulate", *args, "--no-progress", "--checkpoint", str(ck),
                 "--checkpoint-every", "1e-9", "--out", str(out)]) == 0
    samples = round(sc.run.duration / sc.run.sample_interval)
    assert calls.count(True) == samples  # one return per sample after the first
    assert ck.exists() and load(ck, "mujoco-crowd", sc).t > 0.0
    assert_same(never, Result.load(out))


@pytest.mark.parametrize("body", ["legs", "pelvis",
                                  pytest.param("jointed", marks=pytest.mark.slow)])
def test_mujoco_body_resumes_from_an_early_checkpoint(body, monkeypatch, tmp_path):
    """A body model's run resumed in a fresh process from its first checkpoint (its servo's and
    stance legs' state, the hip sites and gains it moved) ends with the uninterrupted run's
    result, array for array."""
    from mjbridge import checkpoint
    from mjbridge.mujoco import engine

    monkeypatch.setattr(engine, "PAUSE_S", 0.0)  # a pause at every sample: the first at 0.1
    args = [*MUJOCO_GROUPS, "--body", body, "--duration", "4"]
    first, ck = tmp_path / "first.npz", tmp_path / "c.npz"
    save = checkpoint.Session.save

    def keep_first(self, *a, **kw):
        save(self, *a, **kw)
        if not first.exists():
            first.write_bytes(self.path.read_bytes())

    monkeypatch.setattr(checkpoint.Session, "save", keep_first)
    assert main(["simulate", *args, "--no-progress", "--checkpoint", str(ck),
                 "--checkpoint-every", "1e-9", "--out", str(tmp_path / "whole.npz")]) == 0
    sc = heavy_scenario(args)
    assert load(first, "mujoco-crowd", sc).t == pytest.approx(sc.run.sample_interval)
    out = tmp_path / "resumed.npz"
    resumed = cli(tmp_path, "simulate", *args, "--no-progress", "--resume", str(first),
                  "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert_same(Result.load(tmp_path / "whole.npz"), Result.load(out))


def test_a_body_runtime_declares_the_state_a_run_changes():
    """A MuJoCo checkpoint keeps a body runtime's declared state (its ``CHECKPOINTED``) and a
    resumed run rebuilds the rest as a fresh run of the scenario does, so every attribute a run
    changes must be declared: after 3 time units (steps on both sides), each undeclared
    attribute of every body's runtime equals a freshly started run's."""
    from mjbridge.mujoco import bodies, engine

    for body in ("legs", "pelvis", "jointed"):
        sc = heavy_scenario([*MUJOCO_GROUPS, "--body", body, "--duration", "3"])
        fresh = engine.MUJOCO.start(sc).crowd.body_runtime
        before = {k: np.array(v, copy=True) for k, v in vars(fresh).items()
                  if isinstance(v, (np.ndarray, float, int))}
        run = engine.MUJOCO.start(sc)
        assert run.advance(3.0) == engine.core.ST_DONE
        rt = run.crowd.body_runtime
        declared = bodies.checkpointed(type(rt))
        changed = [k for k, v in before.items()
                   if not np.array_equal(v, np.asarray(getattr(rt, k)), equal_nan=True)]
        assert changed and set(changed) <= set(declared), (body, changed, declared)
        assert not [k for k, v in vars(rt).items() if k != "crowd" and k not in before
                    and k not in declared and not isinstance(v, tuple)], body


def stopped_at(monkeypatch, sc: Scenario, ck: Path, kind: str, t_stop: float):
    """Run ``sc`` saving checkpoints to ``ck``, stopped (KeyboardInterrupt) at its first pause
    point at or after ``t_stop``, where it saves one; returns that checkpoint, read back."""
    from mjbridge import checkpoint

    def stop(self, held, kind, t, wall, arrays):
        if t >= t_stop:
            self.save(kind, t, wall, arrays())
            raise KeyboardInterrupt

    with monkeypatch.context() as mp:
        mp.setattr(checkpoint.Session, "pause_point", stop)
        with checkpoint.session(sc, ck, math.inf, None), pytest.raises(KeyboardInterrupt):
            simulate(sc)
    return load(ck, kind, sc)


def resumed_from(sc: Scenario, ck: Path) -> Result:
    from mjbridge import checkpoint

    with checkpoint.session(sc, None, math.inf, ck):
        return simulate(sc)


MUJOCO_LATERAL = ["--engine", "mujoco", "--walker"]


@pytest.mark.parametrize("args,stops", [
    ([*HEAVY, *MUJOCO_LATERAL, "hof", "--ramp", "4,1,4", "--duration", "6"], (2.0, 4.0)),
    ([*MUJOCO_LATERAL, "hof-timing", "--span", "millennium-north", "--ramp", "3,1,2",
      "--duration", "4"], (1.0,)),
], ids=["hof ramp", "hof-timing crossing a span"])
def test_mujoco_lateral_results_do_not_depend_on_where_they_pause(monkeypatch, tmp_path, args,
                                                                   stops):
    """The pendulum walkers on MuJoCo (mjbridge.mujoco.lateral) pause at every grid step:
    stopped there and resumed, mid-run (the step's end prepared) and at an arrival (t = 4:
    the next step prepared afresh), or crossing a span (the ties following the walkers'
    places), each gives the uninterrupted result, array for array."""
    sc = heavy_scenario(args)
    whole = simulate(sc)
    for t_stop in stops:
        ck = tmp_path / f"{t_stop}.npz"
        saved = stopped_at(monkeypatch, sc, ck, "mujoco-lateral", t_stop)
        assert saved.t == pytest.approx(t_stop)
        # the pause points' two kinds: the step start prepared, or (after an arrival) not
        assert saved.arrays["loop_ints"][-1] == (0 if t_stop == 4.0 else 1)
        assert_same(resumed_from(sc, ck), whole)


def test_stopped_mujoco_lateral_run_resumes_bit_for_bit(tmp_path):
    """hof's walkers arriving on a heavy deck on the MuJoCo engine: stopped by SIGINT, then
    resumed in a fresh process (its freshly compiled model's feet, leg targets and warm start
    from the checkpoint)."""
    args = [*HEAVY, *MUJOCO_LATERAL, "hof", "--ramp", "4,1,5", "--duration", "24"]
    stop_and_resume(tmp_path, args, signal.SIGINT, heavy_scenario(args))


MUJOCO_RAMP = [*HEAVY, "--engine", "mujoco", "--ramp"]


def test_stopped_mujoco_individual_run_resumes_bit_for_bit(tmp_path):
    """Individual walkers arriving on the MuJoCo engine (each arrival rebuilds the crowd;
    paused at samples inside the stretches between rebuilds): stopped by SIGTERM, then
    resumed in a fresh process."""
    args = [*MUJOCO_RAMP, "2,1,20", "--duration", "120"]
    stop_and_resume(tmp_path, args, signal.SIGTERM, heavy_scenario(args))


@pytest.mark.parametrize("body,args,stops", [
    ("point-mass", ["2,2,4", "--duration", "8"], (1.0, 5.0, 7.0)),
    ("pelvis", ["2,2,2", "--duration", "4", "--frequency-sd", "0"], (3.0,)),
    ("point-mass", ["20,2,4", "--duration", "6"], (2.0, 5.0)),
], ids=["point mass", "pelvis", "deferred events"])
def test_mujoco_individual_results_do_not_depend_on_where_they_pause(monkeypatch, tmp_path,
                                                                      body, args, stops):
    """Individual walkers on the MuJoCo engine paused at every sample and checkpointed at
    every pause, and never paused: the same result, array for array; so is a run stopped
    before the rebuild at t = 4, at the new deck's first pause (t = 5) or later, and resumed;
    for a body model (its joints' samples, its runtime's state and the state its deck was
    opened with) too, and for decks of 20 walkers and more, whose events are deferred
    (mjbridge.mujoco.deferred: their counts carried over)."""
    from mjbridge.mujoco import engine

    args = [*MUJOCO_RAMP, *args, "--body", body]
    sc = heavy_scenario(args)
    monkeypatch.setattr(engine, "PAUSE_S", math.inf)
    never = simulate(sc)
    assert never.stats["rebuilds"] == 2
    monkeypatch.setattr(engine, "PAUSE_S", 0.0)
    out, ck = tmp_path / "r.npz", tmp_path / "c.npz"
    assert main(["simulate", *args, "--no-progress", "--checkpoint", str(ck),
                 "--checkpoint-every", "1e-9", "--out", str(out)]) == 0
    assert_same(never, Result.load(out))
    deferred = ("deferred_events", "deferred_steps", "exact_steps", "alone_steps")
    assert ("deferred_events" in never.stats) == ("20,2,4" in args)
    for t_stop in stops:
        saved = stopped_at(monkeypatch, sc, ck, "mujoco-individual", t_stop)
        assert saved.t == pytest.approx(t_stop)
        resumed = resumed_from(sc, ck)
        assert_same(resumed, never)
        assert [resumed.stats.get(k) for k in deferred] == [never.stats.get(k) for k in deferred]


def test_mujoco_individual_results_do_not_depend_on_the_progress_bar():
    """The bar moves at the runner's pauses, not at stops of its own (a stop restarts the
    step's leg compensation: 3e-10 l0 apart over 45 time units when the bar cut the run every
    20)."""
    sc = heavy_scenario([*MUJOCO_RAMP, "2,2,100", "--duration", "24"])
    assert_same(simulate(sc), simulate(sc, progress=True))


def heavy_scenario(args: list[str]) -> Scenario:
    """The scenario ``mjbridge simulate ARGS`` runs (its checkpoint options are not part)."""
    from mjbridge.cli import build_parser, scenario_from_args

    return scenario_from_args(build_parser().parse_args(["simulate", *args]))


# --------------------------------------------------------------------------- checking
def _checkpointed(tmp_path: Path) -> tuple[Path, list[str]]:
    """A finished short run's checkpoint (saved at every pause point)."""
    ck = tmp_path / "c.npz"
    args = [*HEAVY, "--pedestrians", "40", "--groups", "4", "--duration", "20"]
    assert main(["simulate", *args, "--no-progress", "--checkpoint", str(ck),
                 "--checkpoint-every", "1e-9"]) == 0
    assert ck.exists()
    return ck, args


def test_a_checkpoint_of_another_run_is_refused(tmp_path, capsys):
    ck, args = _checkpointed(tmp_path)
    capsys.readouterr()
    other = [a if a != "20" else "30" for a in args]  # another duration: another scenario
    assert main(["simulate", *other, "--resume", str(ck), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "another scenario" in err
    individual = [*HEAVY, "--individual", "--pedestrians", "40", "--duration", "20"]
    assert main(["simulate", *individual, "--resume", str(ck), "--no-progress"]) == 2
    assert "not of this run's ('analytic-individual')" in capsys.readouterr().err


def test_damaged_or_foreign_checkpoints_are_refused(tmp_path, capsys):
    ck, args = _checkpointed(tmp_path)
    sc = heavy_scenario(args)
    arrays = dict(np.load(ck, allow_pickle=False))
    header = json.loads(str(arrays.pop("header")))

    def write(name, head, **members):
        path = tmp_path / name
        np.savez(path, header=np.array(json.dumps(head)), **{**arrays, **members})
        return path

    cases = {
        write("v.npz", {**header, "format_version": FORMAT_VERSION + 1}): "format version",
        write("k.npz", {**header, "path": "analytic-individual"}): "analytic-individual",
        write("s.npz", header, state_y=arrays["state_y"][:-1]): "state_y",
        write("o.npz", header, state_foot=np.array([{"a": 1}], dtype=object)): "dtype",
    }
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(ck.read_bytes()[:200])
    cases[truncated] = "checkpoint"
    result = tmp_path / "r.npz"
    simulate(sc.with_updates({"run.duration": 2.0})).save(result)
    cases[result] = "not an mjbridge checkpoint"
    for path, words in cases.items():
        with pytest.raises(CheckpointError, match=words):
            load(path, "analytic-crowd", sc).array("state_y", sc and (2 + 6 * 4,))
        assert main(["simulate", *args, "--resume", str(path), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("mjbridge: error:"), err


def test_paths_without_checkpoints_refuse_them_at_once(tmp_path, capsys, monkeypatch):
    """No silent run without checkpoints: every engine path of ``simulate`` checkpoints, but a
    MuJoCo body model whose runtime does not declare its state between steps
    (``CHECKPOINTED``, :func:`mjbridge.mujoco.bodies.checkpointed`) cannot, as P groups or as
    individual walkers: it refuses --checkpoint in one line before anything runs."""
    from mjbridge.mujoco import body_jointed

    monkeypatch.delattr(body_jointed.JointedRuntime, "CHECKPOINTED")
    ck = str(tmp_path / "c.npz")
    for extra in (["--body", "jointed"], ["--body", "jointed", "--ramp", "2,2,10"]):
        assert main(["simulate", "--duration", "5", "--engine", "mujoco", *extra,
                     "--checkpoint", ck]) == 2
        err = capsys.readouterr().err
        assert "not available" in err and "not declared" in err and err.count("\n") == 1
    assert not Path(ck).exists()


# --------------------------------------------------------------------------- slow: every path
SLOW_RUNS = {
    "mujoco groups": ["simulate", "--engine", "mujoco", "--pedestrians", "40", "--groups", "4",
                      "--duration", "2000"],
    "mujoco individual": ["simulate", "--engine", "mujoco", "--ramp", "4,1,20",
                          "--duration", "400"],
    "mujoco body": ["simulate", "--engine", "mujoco", "--body", "pelvis", "--pedestrians", "8",
                    "--groups", "2", "--duration", "2000"],
    "accurate groups": ["simulate", "--engine", "accurate", "--pedestrians", "40", "--groups",
                        "4", "--duration", "20000"],
    "span crossing": ["simulate", "--span", "millennium-north", "--ramp", "20,2,20",
                      "--duration", "2000"],
    "accurate span crossing": ["simulate", "--engine", "accurate", "--span", "millennium-north",
                               "--ramp", "4,1,20", "--duration", "400"],
    "mujoco jointed": ["simulate", "--engine", "mujoco", "--body", "jointed", "--pedestrians",
                       "8", "--groups", "2", "--duration", "2000"],
    "span placed": ["simulate", "--span", "millennium-north", "--pedestrians", "40",
                    "--groups", "40", "--duration", "20000"],
    "P = 2000 groups": ["simulate", *HEAVY, "--pedestrians", "2000", "--groups", "2000",
                        "--duration", "1500"],
    "lateral hof": ["simulate", *HEAVY, "--walker", "hof", "--pedestrians", "4000",
                    "--duration", "100000"],
    "lateral phase": ["simulate", *HEAVY, "--walker", "phase", "--pedestrians", "4000",
                      "--duration", "100000"],
    "lateral hof-timing": ["simulate", *HEAVY, "--walker", "hof-timing", "--pedestrians",
                           "4000", "--duration", "100000"],
    "mujoco lateral hof": ["simulate", "--engine", "mujoco", "--walker", "hof",
                           "--pedestrians", "20", "--duration", "20000"],
}


@pytest.mark.slow
@pytest.mark.parametrize("progress", [False, True])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("case", list(SLOW_RUNS))
def test_every_path_stops_within_a_few_seconds(tmp_path, case, sig, progress):
    """Each engine and path, with and without its progress bar, stopped 4 s after its start
    (past the imports and the compiled code's loading): its exit code within a few seconds,
    no result file."""
    out = tmp_path / "r.npz"
    args = [*SLOW_RUNS[case], "--out", str(out), *([] if progress else ["--no-progress"])]
    code, latency, err = interrupt(tmp_path, args, sig, after=4.0 if "mujoco" not in case
                                   else 8.0)
    assert code == CODES[sig], err[-2000:]
    assert latency < 3.0, latency
    assert not out.exists() and no_partial_files(tmp_path) == []


SLOW_COMMANDS = {
    "floquet": ["floquet", "--scenario", HEAVY[1], "--pedestrians", "400"],
    "damping": ["damping", "--walker", "hof", "--pedestrians", "200"],
    "critical": ["critical", "--walker", "hof"],
    "sweep": None,
    "reproduce": ["reproduce", "fig3", "--out", "{tmp}/rep", "--no-progress"],
}


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("command", list(SLOW_COMMANDS))
def test_every_command_stops_within_a_few_seconds(tmp_path, command, sig):
    args = SLOW_COMMANDS[command]
    if args is None:
        from tests.test_reliability_sweeps import _sweep

        args = ["sweep", str(_sweep(tmp_path, duration=2e6, interval=10.0)), "--jobs=2",
                "--no-progress"]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    code, latency, err = interrupt(tmp_path, args, sig, after=5.0)
    assert code == CODES[sig], err[-2000:]
    assert latency < 3.0, latency
