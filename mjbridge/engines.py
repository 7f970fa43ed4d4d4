"""The engines, declared once, and one entry point for every run: ``simulate(scenario) -> Result``.

Each engine implements :class:`mjbridge.core.Engine` (``start`` a run, ``advance`` it to a time
or a number of mid-stance sections, read its ``state``, make its ``result``); simulate, the
Floquet section map and the MuJoCo engine's shooting all drive engines through it. The biped is
every engine's own crowd; another walker model names, per engine, the module of that engine
that runs it (:attr:`mjbridge.walkers.base.WalkerModel.runs`), which :func:`runner` imports.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from mjbridge import surfaces
from mjbridge.checkpoint import unsupported
from mjbridge.engine_table import ENGINES, EngineEntry  # noqa: F401  (the table, re-exported)
from mjbridge.errors import MjbridgeError
from mjbridge.limits import check_run
from mjbridge.walkers import get

if TYPE_CHECKING:
    from types import ModuleType

    from mjbridge.core import Engine
    from mjbridge.params import Scenario
    from mjbridge.result import Result
    from mjbridge.walkers.base import WalkerModel


def get_engine(name: str) -> Engine:
    """The engine registered as ``name``.

    Raises:
        MjbridgeError: unknown name, or the engine's dependencies are not installed.
    """
    if name not in ENGINES:
        raise MjbridgeError(f"unknown engine {name!r}; choose from {', '.join(ENGINES)}")
    entry = ENGINES[name]
    try:
        return getattr(import_module(entry.module), entry.attr)
    except ImportError as exc:
        raise MjbridgeError(f"the {name} engine is not available: {exc}") from None


def check_checkpoints(scenario: Scenario) -> str:
    """The engine path that checkpoints ``scenario``'s run (:mod:`mjbridge.checkpoint`).

    Raises:
        CheckpointError: the run takes a path that cannot save and resume its state.
    """
    run = scenario.run
    if run.engine == "mujoco":
        if scenario.walker.model != "biped":  # the pendulum walkers (mjbridge.mujoco.lateral)
            return "mujoco-lateral"
        refusal = get_engine(run.engine).checkpoint_refusal(scenario)
        if refusal is not None:
            raise unsupported(refusal)
        return "mujoco-individual" if scenario.walkers.enabled else "mujoco-crowd"
    if run.engine not in ("analytic", "accurate"):
        raise unsupported(f"the {run.engine} engine (the analytic, accurate and mujoco engines' "
                          "runs checkpoint)")
    if scenario.walker.model != "biped":  # the lateral models' deck integrator
        return "analytic-deck"
    if scenario.walkers.enabled:
        if scenario.surface.kind == "span":
            return f"{run.engine}-crossing"
        return "analytic-individual"
    return f"{run.engine}-crowd"


def runner(model: WalkerModel, engine: str) -> ModuleType | None:
    """The module of ``engine`` that runs ``model`` (its ``simulate(model, scenario, *,
    progress)``; the analytic one's ``deck_run`` too), or None where the engine's own crowd is
    the model (the biped: :meth:`mjbridge.core.Engine.simulate`).

    Raises:
        MjbridgeError: the model does not run on ``engine``.
    """
    if engine not in model.engines:
        raise MjbridgeError(f"walker model {model.name!r} runs on the "
                            f"{' or '.join(model.engines)} engine, not {engine!r}")
    name = model.runs[engine]
    return None if name is None else import_module(name)


def simulate(scenario: Scenario, *, progress: bool = False) -> Result:
    """Run ``scenario``: its walker model (``scenario.walker``) on its engine.

    Args:
        scenario: what to simulate.
        progress: show a progress bar on stderr.

    Returns:
        The :class:`~mjbridge.result.Result` (the same type from every engine and model).
    """
    check_run(scenario)  # refuse a run that cannot fit in memory before allocating it
    surfaces.get(scenario.surface.kind).check_run(scenario)
    model = get(scenario.walker.model)
    run = runner(model, scenario.run.engine)
    if run is None:
        return get_engine(scenario.run.engine).simulate(scenario, progress=progress)
    return run.simulate(model, scenario, progress=progress)
