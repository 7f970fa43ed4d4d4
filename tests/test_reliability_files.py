"""Reliability of files: atomic saving (SIGKILL during a save), damaged result files refused by
every reader with one line, output paths checked before any work."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.lib import format as npy

import mjbridge
from mjbridge import Result
from mjbridge.cli import main
from mjbridge.errors import ResultError
from tests.conftest import make_scenario

READERS = ("load", "plot", "render", "render-frame")


def assert_clean(rc: int, err: str, *names: str) -> None:
    """Exit code 2, one line on stderr naming ``names``, no traceback."""
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("mjbridge: error: "), err
    assert "Traceback" not in err
    for name in names:
        assert str(name) in err, (name, err)


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    """A real run (N = 400 in P = 4 on the bridge, 20 time units), saved."""
    result = mjbridge.simulate(make_scenario(duration=20.0))
    return result.save(tmp_path_factory.mktemp("good") / "run.npz")


def _members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def _rezip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=True)
    return buf.getvalue()


def _forged_header(shape: tuple, descr: str = "<f8") -> bytes:
    buf = io.BytesIO()
    npy.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue() + b"\0" * 64


def _variants(good: Path, folder: Path) -> list[Path]:
    """Damaged copies of ``good``: truncations, bit flips, forged headers, wrong arrays/meta."""
    data = good.read_bytes()
    rng = np.random.default_rng(11)
    out = []

    def put(name: str, blob: bytes) -> None:
        p = folder / f"{len(out):03d}-{name}.npz"
        p.write_bytes(blob)
        out.append(p)

    put("empty", b"")
    for cut in sorted({1, 10, 100, len(data) // 2, len(data) - 22, len(data) - 1,
                       *rng.integers(1, len(data), 12).tolist()}):
        put(f"cut{cut}", data[:cut])
    for k in range(20):
        blob = bytearray(data)
        for pos in rng.integers(0, len(data), 1 + k % 3):
            blob[pos] ^= 1 << int(rng.integers(0, 8))
        put(f"flip{k}", bytes(blob))
    put("random", rng.integers(0, 256, 5000, dtype=np.uint8).tobytes())
    members = _members(good)
    arrays = {n[:-4]: np.load(io.BytesIO(b), allow_pickle=False) for n, b in members.items()}
    s, p = arrays["body"].shape[:2]

    def change(name: str, **new) -> None:
        m = dict(members)
        for key, value in new.items():
            if value is None:
                m.pop(f"{key}.npy")
            else:
                m[f"{key}.npy"] = value if isinstance(value, bytes) else _npy(value)
        out.append(_rezip(folder / f"{len(out):03d}-{name}.npz", m))

    change("huge-body", body=_forged_header((10**12, p, 6)))
    change("huge-t", t=_forged_header((2**40,)))
    change("huge-text", scenario=_forged_header((), "<U1000000000"))
    change("object", masses=_npy(np.array([object()] * p, dtype=object)))
    for key in ("t", "body", "foot", "planned", "footsteps", "masses", "final_state"):
        change(f"missing-{key}", **{key: None})
        a = arrays[key]
        change(f"shape-{key}", **{key: np.zeros((*a.shape[:-1], a.shape[-1] + 1)
                                              if a.ndim else (3,), a.dtype)})
        if a.dtype != bool:
            change(f"nan-{key}", **{key: np.full_like(a, np.nan)})
            change(f"inf-{key}", **{key: np.where(np.arange(a.size).reshape(a.shape) == 0,
                                                  np.inf, a)})
            change(f"f32-{key}", **{key: a.astype(np.float32)})
            change(f"int-{key}", **{key: a.astype(np.int64)})
    change("body-other-groups", body=np.zeros((s, p + 1, 6)))
    change("t-decreasing", t=arrays["t"][::-1].copy())
    change("steps-biped", footsteps=np.where(np.arange(12) == 1, 99.0, arrays["footsteps"]))
    meta = json.loads(str(arrays["meta"]))
    scenario = json.loads(str(arrays["scenario"]))
    for name, text in (("list", "[1, 2]"), ("garbage", "{not json"), ("nested", "[" * 100000),
                       ("engine", json.dumps({**meta, "engine": 5})),
                       ("falls", json.dumps({**meta, "falls": [{"biped": 99, "time": 1,
                                                                "reason": "x"}]})),
                       ("end", json.dumps({**meta, "end_time": float("nan")})),
                       ("nokey", json.dumps({k: v for k, v in meta.items() if k != "end_time"}))):
        change(f"meta-{name}", meta=np.array(text))
    for name, text in (("garbage", "{"), ("groups", json.dumps(
            {**scenario, "crowd": {**scenario["crowd"], "groups": 3}})),
            ("type", json.dumps({**scenario, "crowd": 5}))):
        change(f"scenario-{name}", scenario=np.array(text))
    change("extra-member", **{"evil": np.zeros(3)})
    return out


@pytest.fixture(scope="module")
def damaged(saved, tmp_path_factory) -> list[Path]:
    return _variants(saved, tmp_path_factory.mktemp("damaged"))


def _identical(path: Path, good: Result) -> bool:
    back = Result.load(path)
    return back.scenario == good.scenario and all(
        np.array_equal(getattr(back, k), getattr(good, k)) for k in Result.member_names())


def test_every_damaged_file_is_refused_by_load_result(saved, damaged):
    good = Result.load(saved)
    refused = 0
    for path in damaged:
        try:
            ok = _identical(path, good)
        except ResultError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
            refused += 1
            continue
        # a flip in a part of the zip no reader uses (a timestamp) leaves the data intact
        assert ok and "flip" in path.name, path
    assert refused >= len(damaged) - 5


@pytest.mark.parametrize("reader", READERS)
def test_readers_refuse_damaged_files_with_one_line(saved, damaged, reader, tmp_path, capsys):
    good = Result.load(saved)
    for path in damaged[::3] if reader.startswith("render") else damaged:
        try:
            _identical(path, good)
            continue  # intact data: not a damaged file
        except ResultError:
            pass
        if reader == "load":
            args = ["plot", str(path), "--out", str(tmp_path / "x.png")]
            out = tmp_path / "x.png"
        elif reader == "plot":
            args = ["plot", str(path), "--out", str(tmp_path / "x.svg")]
            out = tmp_path / "x.svg"
        elif reader == "render":
            args = ["render", str(path), "--out", str(tmp_path / "x.mp4"), "--no-progress"]
            out = tmp_path / "x.mp4"
        else:
            args = ["render-frame", str(path), "--time", "1", "--out", str(tmp_path / "x.png")]
            out = tmp_path / "x.png"
        assert_clean(main(args), capsys.readouterr().err, path.name)
        assert not out.exists()


# ------------------------------------------------------------------------- atomic saving
SAVER = """
import signal, sys, time
import numpy as np
# SIGINT as an interactive process gets it, whatever this process inherited (ignored or blocked)
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {{signal.SIGINT}})
sys.path.insert(0, {root!r})
from tests.test_reliability_files import synthetic
big = synthetic(int(sys.argv[2]), 8, 1)
print("ready", flush=True)
while True:
    big.save(sys.argv[1])
"""


def synthetic(samples: int, groups: int, seed: int) -> Result:
    """A valid result of random arrays (incompressible, so saving it takes a while)."""
    rng = np.random.default_rng(seed)
    sc = make_scenario(pedestrians=groups, groups=groups, duration=0.1 * samples)
    s, p = samples, groups
    t = 0.1 * np.arange(s)
    return Result(scenario=sc, engine="analytic", t=t, bridge_x=rng.normal(size=s),
                  bridge_v=rng.normal(size=s), body=rng.normal(size=(s, p, 6)),
                  foot=rng.normal(size=(s, p, 2)), next_foot=rng.normal(size=(s, p, 2)),
                  planned=rng.random((s, p)) < 0.5, footsteps=np.zeros((0, 12)),
                  step_frequencies=np.full(p, 0.6), step_lengths=np.full(p, 0.5),
                  masses=np.ones(p), line_x=np.zeros(p), extra_leg_work=np.zeros((p, 2)),
                  end_time=float(t[-1]), final_state=np.zeros(2 + 6 * p))


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGKILL, signal.SIGINT])
def test_killed_save_leaves_the_earlier_file_intact(tmp_path, sig):
    path = tmp_path / "big.npz"
    old = synthetic(2000, 2, 0)
    old.save(path)
    before = path.read_bytes()
    root = str(Path(__file__).resolve().parent.parent)
    proc = subprocess.Popen([sys.executable, "-c", SAVER.format(root=root), str(path), "150000"],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.2 + 0.3 * np.random.default_rng(int(sig)).random())
        proc.send_signal(sig)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            status = Path(f"/proc/{proc.pid}/status").read_text()
            masks = [line for line in status.splitlines() if line.startswith(("State", "Sig"))]
            raise AssertionError(f"the saver did not end 30 s after {sig!r}: {masks}") from None
    finally:
        proc.kill()
        proc.wait()
    back = Result.load(path)  # the old file or a complete new one, never a partial one
    if path.read_bytes() == before:
        assert back.t.size == 2000
    else:
        assert back.t.size == 150000 and back.groups == 8
    others = [p for p in tmp_path.iterdir() if p != path]
    if sig == signal.SIGINT:
        assert others == []  # an interrupted save removes its temporary file
    assert all(p.name.startswith(".") for p in others)


def test_a_failed_figure_keeps_the_earlier_figure(saved, tmp_path, monkeypatch):
    from mjbridge import plots

    out = tmp_path / "fig.png"
    plots.plot_result(saved, out, width=600, height=600)
    before = out.read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("matplotlib.figure.Figure.savefig", boom)
    with pytest.raises(KeyboardInterrupt):
        plots.plot_result(saved, out, width=600, height=600)
    assert out.read_bytes() == before and list(tmp_path.iterdir()) == [out]


# ------------------------------------------------------------------------- output paths
def _bad_outs(tmp_path: Path, suffix: str) -> list[tuple[str, str]]:
    afile = tmp_path / "afile.txt"
    afile.write_text("x")
    folder = tmp_path / f"folder{suffix}"
    folder.mkdir()
    return [(str(tmp_path), "is a folder"), (str(folder), "is a folder"),
            (str(afile / f"x{suffix}"), "is a file"),
            (str(afile / "sub" / f"x{suffix}"), "is a file"),
            (str(tmp_path / "missing" / f"x{suffix}"), "does not exist"),
            (str(tmp_path / "missing" / "deeper" / f"x{suffix}"), "does not exist"),
            (str(tmp_path / "x.wrong"), "cannot write"), (str(tmp_path / "noext"), "cannot write")]


@pytest.mark.parametrize("command,suffix", [("simulate", ".npz"), ("plot", ".png"),
                                            ("render", ".mp4"), ("render-frame", ".png")])
def test_bad_output_paths_refused_before_any_work(command, suffix, saved, tmp_path, capsys,
                                                  monkeypatch):
    def no_work(*a, **k):
        raise AssertionError("work started before the output path was checked")

    monkeypatch.setattr("mjbridge.engines.simulate", no_work)
    monkeypatch.setattr("mjbridge.result.Result.load", no_work)
    for out, why in _bad_outs(tmp_path, suffix):
        if command == "simulate":
            args = ["simulate", "--groups", "400", "--pedestrians", "400", "--duration", "4000",
                    "--out", out]
        elif command == "render-frame":
            args = [command, str(saved), "--time", "1", "--out", out]
        else:
            args = [command, str(saved), "--out", out]
        assert_clean(main(args), capsys.readouterr().err, "--out", why)


def test_unwritable_folder_refused(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    real = os.access
    # as root every folder is writable to os.access: deny this one explicitly
    monkeypatch.setattr("mjbridge.files.os.access",
                        lambda p, mode: False if Path(p) == locked else real(p, mode))
    for args in (["simulate", "--duration", "5"], ["plot", str(tmp_path / "r.npz")]):
        suffix = ".npz" if args[0] == "simulate" else ".png"
        assert_clean(main([*args, "--out", str(locked / f"x{suffix}")]),
                     capsys.readouterr().err, "not writable")


def test_reproduce_report_path_checked(tmp_path, capsys):
    afile = tmp_path / "f"
    afile.write_text("x")
    assert_clean(main(["reproduce", "all", "--out", str(afile / "sub")]),
                 capsys.readouterr().err, "is a file")
    assert_clean(main(["reproduce", "all", "--out", str(tmp_path), "--report",
                       str(tmp_path / "r.txt")]), capsys.readouterr().err, "--report")
    # an experiment whose rows are not updated in place, or a report that is not there yet,
    # is refused before anything runs
    report = tmp_path / "r.md"
    assert_clean(main(["reproduce", "fig2e", "--out", str(tmp_path), "--report", str(report)]),
                 capsys.readouterr().err, "--report needs")
    assert_clean(main(["reproduce", "models", "--out", str(tmp_path), "--report", str(report)]),
                 capsys.readouterr().err, "no report to update")
    assert not any(tmp_path.glob("*.json"))


def test_internal_error_is_one_line_and_a_traceback_file(monkeypatch, capsys):
    from mjbridge import cli

    def bug(*a, **k):
        raise RuntimeError("a bug\nover two lines")

    monkeypatch.setattr(cli, "_cmd_presets", bug)
    assert cli.main(["presets"]) == cli.EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "RuntimeError" in err
    where = Path(err.split("traceback written to ")[1].split(";")[0])
    assert "Traceback" in where.read_text() and "a bug" in where.read_text()
    where.unlink()
    with pytest.raises(RuntimeError):
        cli.main(["--debug", "presets"])


@pytest.mark.parametrize("after", [0, 3])
def test_interrupted_video_leaves_no_playable_file(saved, tmp_path, monkeypatch, after):
    """Ctrl-C while frames are encoded: no partial video at --out, the earlier one kept."""
    from mjbridge import render

    out = tmp_path / "clip.mp4"
    render.render_video(saved, out, fps=5, width=64, height=48, end=2.0, progress=False)
    before = out.read_bytes()
    real = render.Scene.render
    count = {"n": 0}

    def interrupted(self, t):
        count["n"] += 1
        if count["n"] > after:
            raise KeyboardInterrupt
        return real(self, t)

    monkeypatch.setattr(render.Scene, "render", interrupted)
    assert main(["render", str(saved), "--out", str(out), "--fps", "5", "--width", "64",
                 "--height", "48", "--no-progress"]) == 130
    assert out.read_bytes() == before and list(tmp_path.iterdir()) == [out]
    out.unlink()
    assert main(["render", str(saved), "--out", str(out), "--fps", "5", "--width", "64",
                 "--height", "48", "--no-progress"]) == 130
    assert list(tmp_path.iterdir()) == []
