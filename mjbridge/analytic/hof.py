"""The ``hof`` and ``hof-timing`` walkers (:mod:`mjbridge.walkers.hof`) on the analytic engine.

The model's declaration supplies the walkers (its seeded draws), their parameter and state rows
and its compiled kernels; the deck integrator (:mod:`mjbridge.analytic.deck`) runs them with
the deck, and the Result is the lateral models' layout (:func:`mjbridge.lateral.assemble`).
"""

from __future__ import annotations

import numpy as np

from mjbridge import checkpoint
from mjbridge.analytic import deck
from mjbridge.limits import check_run


def deck_run(model, scenario, surface=None, *, store_states: bool = True,
             sample_interval: float | None = None, session: checkpoint.Session | None = None,
             coupling: str = "auto"):
    """Integrate ``scenario``'s walkers of ``model`` (a :class:`~mjbridge.walkers.hof.Hof`) with
    the deck ``surface`` (default: the scenario's, :func:`mjbridge.lateral.surface_vector`).

    Args:
        store_states: keep the walkers' states at every sample (False: the deck and the force
            only, e.g. a long damping run).
        sample_interval: the samples' interval (default ``run.sample_interval``).
        session: the run's checkpoints (:func:`mjbridge.analytic.deck.integrate`).
        coupling: how an event reaches the rest of the crowd (``auto``, ``exact``,
            ``deferred``: :func:`mjbridge.analytic.deck.integrate`).

    Returns:
        ``(run, crowd, rows)``: the :class:`~mjbridge.lateral.DeckRun`, the drawn walkers
        (:class:`~mjbridge.walkers.hof.Crowd`) and the parameter rows at the run's end.
    """
    if surface is None:
        surface = deck.surface_vector(scenario)
    crowd, n = model._crowd(scenario)
    on_span = surface[0] == deck.SURF_SPAN
    if on_span:  # crossers are simulated from y = 0 to L only
        arrive = (scenario.walkers.arrival_times(scenario.run.duration,
                                                 scenario.crowd.pedestrians)
                  if scenario.walkers.enabled else None)
        where = deck.span_walkers(scenario, n, arrive)
        window = (where.arrive, where.depart) if where.crossing else ()
        rows, states, first = model._rows(scenario, crowd, *window, freeze=bool(window))
        extra = {"positions": where.positions,
                 "initial": deck.initial_deck(scenario, surface),
                 "frozen_off_span": bool(window)}
    else:
        rows, states, first = model._rows(scenario, crowd,
                                          *(deck.schedule(scenario)
                                            if scenario.walkers.enabled else ()))
        extra = {"depart_column": model.P_DEPART}  # a fallen walker's departure passes on
    run = deck.integrate(model.KERNELS, surface, states, rows, first, scenario.run.duration,
                         scenario.run.timestep,
                         sample_interval or scenario.run.sample_interval,
                         model._max_steps(scenario.walker.params, scenario.run.duration),
                         store_states=store_states,
                         leave_on_fall=scenario.walkers.enabled, session=session,
                         coupling=coupling, **extra)
    return run, crowd, run.params


def simulate(model, scenario, *, progress: bool = False):
    """Run ``scenario``'s ``hof`` / ``hof-timing`` crowd (``model``) to a Result (the lateral
    models' layout; individual walkers NaN off the deck, only their footfalls on it).
    ``progress`` is accepted for the runner interface. The run saves and resumes the open
    checkpoints (:mod:`mjbridge.checkpoint`) of ``scenario``."""
    check_run(scenario)
    run, crowd, rows = deck_run(model, scenario, session=checkpoint.session_for(scenario))
    s = run.states
    p = scenario.walker.params
    result = deck.assemble(
        scenario, run, engine="analytic", lateral=s[:, :, model.W_Y],
        lateral_velocity=s[:, :, model.W_YDOT], foot=s[:, :, model.W_U], height=crowd.length,
        speed=np.full(crowd.mass.size, scenario.biped.speed),
        step_frequencies=np.full(crowd.mass.size, 2.0 * p.lateral_frequency),
        masses=crowd.mass * crowd.weight, stats={"walker_model": model.name},
        fall_reason="foot placement beyond the pendulum length")
    deck.mark_schedule(scenario, result, rows, model.P_ARRIVE, model.P_DEPART)
    return result
