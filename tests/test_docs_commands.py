"""Every shell command that the README and the documentation show runs as written.

The commands are read from the pages themselves (``scripts/docs_pages.py``): every line of every
``bash`` block, and every ``python`` block as one command (``python-block ...``), of README.md
and docs/**/*.md, with the files those pages include
(``models/README.md``, ``examples/README.md``, ``benchmarks/README.md``, REPRODUCTION.md).
Each page's commands run in order, as ``bash -c LINE``, in a fresh copy of the repository's
files (what a clone has), so a command may use what an earlier one on its page wrote.

Which run when (first matching rule of ``RULES`` on the command without its comment):

* ``quick``: a listing, a closed form or a run of a few seconds once compiled, needing nothing
  but the clone (about 2 s of CPU each, mostly start-up); run by the default suite, each
  distinct command once, all in one fresh copy;
* ``slow``: everything else, and every command no rule names; run with ``pytest -m slow``;
* ``excluded``: never run here, each with its reason (set-up commands that CI itself runs,
  placeholders for a machine of the user's, runs of half an hour or more).

A rule that matches no command fails the suite, so an exclusion cannot outlive its command, and
a new command is at least run by the slow suite until a rule calls it quick.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import docs_pages  # noqa: E402
import make_pictures  # noqa: E402

QUICK, SLOW, EXCLUDED = "quick", "slow", "excluded"
SETUP = "set-up: a new virtual environment installed from the package index"

# (regex on Command.key, class, reason); the first that matches wins.
RULES: list[tuple[str, str, str]] = [
    (r"^python3 -m venv .* pip install \. '&&' mjbridge simulate ", EXCLUDED,
     SETUP + "; its run is the first command of docs/rendering.md (slow suite)"),
    (r"^python3 -m venv .* pip install -e '\.\[test\]' '&&' pytest$", EXCLUDED,
     SETUP + "; .ci/run runs this very line (its `pytest` is this suite)"),
    (r"^pip install -e '\.\[docs\]'$", EXCLUDED, "installs from the package index; .ci/run "
     "runs it"),
    (r"^pip install -e '\.\[sweep\]'$", EXCLUDED, "installs from the package index; the test "
     "extra, which .ci/run installs, holds the sweep extra's packages"),
    (r"^scripts/check_oldest\.sh$", EXCLUDED,
     "builds .venv-oldest with the oldest supported mujoco and numba from the package index"),
    (r"^mkdocs build --strict$", EXCLUDED, ".ci/run builds the site itself"),
    (r"^pytest --nbmake examples/tour\.ipynb$", EXCLUDED, ".ci/run executes the notebook itself"),
    (r"--scheduler tcp://HOST:", EXCLUDED, "HOST stands for the user's own Dask scheduler"),
    (r"^mjbridge reproduce all --out ", EXCLUDED,
     "the full report: every experiment of the paper on its full grids, hours on 2 cores "
     "(its --quick form runs in the slow suite)"),
    (r"^mjbridge reproduce (arup|bodies|fig2b)$|^mjbridge reproduce fig2b --out", EXCLUDED,
     "one experiment on its full grids (sweeps of many long runs); the experiments' --quick "
     "paths are run by tests/test_reproduce.py and `mjbridge reproduce all --quick`"),
    (r"^python scripts/span_onsets\.py$", EXCLUDED, "every span and model: ~30 min on 2 cores"),
    (r"^MJBRIDGE_MAX_RUN_SECONDS=\d+ python scripts/body_rows\.py \w[\w-]* --columns ramp$",
     EXCLUDED,
     "a body's row on Arup's whole ramp (individual walkers on MuJoCo): hours per seed; the "
     "stop at the onset it uses is tested in tests/test_stop_at_onset.py"),
    (r"^python-block .*register\(BodyModel\(", EXCLUDED,
     "a worked example of a new body model: it needs the MJCF file its text tells you to write"),
    (r"^python benchmarks/bench_scale\.py$", EXCLUDED,
     "all the benchmark tables: ~10 min of timings; its --quick form runs in the slow suite"),
    (r"^mjbridge simulate --scenario examples/heavy_deck\.toml .*--resume ", EXCLUDED,
     "continues the run above after a stop; tests/test_interrupts.py stops runs and resumes "
     "them"),
    # quick: listings, closed forms, short runs (a few seconds each once compiled)
    (r"^mjbridge (presets|walkers|spans|reproduce --list)$", QUICK, ""),
    (r"^mjbridge sweep-status ", QUICK, ""),
    (r"^lint-imports --no-cache$", QUICK, ""),
    (r"^mjbridge floquet --surface ground --step-frequency 0\.6$", QUICK, ""),
    (r"^mjbridge (damping|critical) .*--(damping-)?method closed-form", QUICK, ""),
    (r"^mjbridge simulate --scenario examples/scenario\.toml --pedestrians 300$", QUICK, ""),
    (r"^mjbridge simulate --surface treadmill ", QUICK, ""),
    (r"^python scripts/span_onsets\.py --table ", QUICK, ""),
]


def classify(command: docs_pages.Command) -> tuple[str, str, str | None]:
    """(class, reason, the rule's pattern) of a command; unnamed commands are slow."""
    for pattern, cls, reason in RULES:
        if re.search(pattern, command.key):
            return cls, reason, pattern
    return SLOW, "", None


def page_commands(page: str) -> list[docs_pages.Command]:
    return docs_pages.commands(page, python=True)


def every_command() -> list[docs_pages.Command]:
    return [c for page in docs_pages.pages() for c in page_commands(page)]


COMMANDS = every_command()
PAGES = sorted({c.page for c in COMMANDS})


def test_the_pages_show_commands_and_each_rule_names_one():
    assert len(COMMANDS) > 50  # the extraction reads the pages' blocks
    keys = [c.key for c in COMMANDS]
    stale = [p for p, _, _ in RULES if not any(re.search(p, k) for k in keys)]
    assert not stale, f"rules that match no command of the docs: {stale}"
    for pattern, cls, reason in RULES:
        assert cls != EXCLUDED or reason, f"exclusion {pattern} states no reason"


def test_the_readme_test_command_is_pytest():
    """CI (.ci/run) runs the README's test command: it stays `pytest`."""
    test_command = docs_pages.commands("README.md")[1].line
    assert test_command.endswith("&& pytest")
    assert test_command in (ROOT / ".ci" / "run").read_text().splitlines()


def test_the_readme_tours_every_command():
    """The README's table has one row per subcommand of `mjbridge --help`, and no other."""
    import argparse

    from mjbridge.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    rows = re.findall(r"^\| `mjbridge ([\w-]+)` \|", docs_pages.read("README.md"), re.MULTILINE)
    assert sorted(rows) == sorted(sub.choices)


def test_the_pictures_come_from_commands_the_docs_show():
    keys = {c.key for c in COMMANDS}
    marked = make_pictures.marked_blocks()
    assert {n for _, _, pics in marked for n in pics} == {"run.png", "crowd.png"}
    for model, method in [("biped", ""), ("phase", " --method closed-form")]:
        assert make_pictures.DAMPING_COMMAND.format(model=model, f=1.03, method=method) in keys
    images = {p.name for p in (ROOT / "docs" / "images").iterdir()}
    # the two other pictures, the jointed body's gait and its crowd on the deck, come from
    # scripts whose commands the docs show beside them
    gait = "python scripts/jointed_gait_plot.py"
    assert gait in (ROOT / "docs" / "bodies.md").read_text()
    assert 'Path("docs/images/jointed_gait.png")' in (ROOT / "scripts"
                                                      / "jointed_gait_plot.py").read_text()
    still = "python scripts/render_bodies.py --bodies jointed --still docs/images/jointed_deck.png"
    assert still in (ROOT / "docs" / "bodies.md").read_text().replace("\n", " ")
    assert images == {"run.png", "crowd.png", make_pictures.DAMPING, "jointed_gait.png",
                      "jointed_deck.png"}


def _fresh_copy(dest: Path) -> Path:
    """The repository's files as a clone has them (no environment, caches or outputs)."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                            capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.fail(f"git ls-files failed in {ROOT}: {listed.stderr.strip()}")
    for name in filter(None, listed.stdout.split("\0")):
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    return dest


def _env() -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def _run(c: docs_pages.Command, work: Path, timeout: float) -> None:
    env = _env()
    if c.code is not None:  # import the installed mjbridge (and its compiled cache), not the copy's
        env["PYTHONSAFEPATH"] = "1"
    done = subprocess.run(["bash", "-c", c.line], cwd=work, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, (
        f"{c.page}: `{c.line}` exited {done.returncode}:\n{done.stderr[-2000:]}")


def test_quick_commands_run_as_written(tmp_path):
    work = _fresh_copy(tmp_path / "clone")
    quick = {c.key: c for c in COMMANDS if classify(c)[0] == QUICK}
    assert quick
    for c in quick.values():
        _run(c, work, timeout=900)  # the first run after a change compiles (minutes)


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if any(
    classify(c)[0] != EXCLUDED for c in page_commands(p))])
def test_every_command_runs_as_written(page, tmp_path):
    """Quick and slow commands of the page, in order (an excluded one is never run)."""
    work = _fresh_copy(tmp_path / "clone")
    for c in page_commands(page):
        if classify(c)[0] != EXCLUDED:
            _run(c, work, timeout=3600)


def summary() -> str:
    """The commands by class, with the exclusions' reasons (python tests/test_docs_commands.py)."""
    lines, counts = [], {QUICK: 0, SLOW: 0, EXCLUDED: 0}
    for c in COMMANDS:
        cls, reason, _ = classify(c)
        counts[cls] += 1
        lines.append(f"{cls:8} {c.page}: {c.key}" + (f"  [{reason}]" if reason else ""))
    lines.append(", ".join(f"{k} {v}" for k, v in counts.items()) + f", total {len(COMMANDS)}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(summary())
