"""The phase oscillators (:mod:`mjbridge.walkers.phase`) on the analytic engine.

The model's declaration supplies the walkers' draws, their rows' layout and the compiled
kernels; the deck integrator (:mod:`mjbridge.analytic.deck`) runs them with the deck, and the
Result is the lateral models' layout with the phase mapped as the declaration's docstring says.
"""

from __future__ import annotations

import math

import numpy as np

from mjbridge import checkpoint
from mjbridge.analytic import deck
from mjbridge.errors import ScenarioError
from mjbridge.walkers.phase import (
    KERNELS,
    N_PARAMS,
    P_ALPHA,
    P_ARRIVE,
    P_COUPLING,
    P_DECK,
    P_DEPART,
    P_FORCE,
    P_FREEZE,
    P_OMEGA,
    S_ON,
    S_THETA,
    PhaseParams,
    _check,
    deck_frequency,
    draw_walkers,
    phase_rates,
)


def deck_run(scenario, params: PhaseParams, n: int, weight: float, *, arrive=None, depart=None,
             store_states: bool = True, session: checkpoint.Session | None = None):
    """Draw ``n`` oscillators of ``weight`` walkers each and integrate them on the surface
    (all on the deck from t = 0 unless ``arrive`` / ``depart`` times are given; on a span
    they step on at y = 0 and off at y = L, :func:`mjbridge.lateral.span_walkers`);
    ``session``: the run's checkpoints (:func:`mjbridge.analytic.deck.integrate`).

    Returns:
        ``(run, omega, rows)``: the :class:`~mjbridge.lateral.DeckRun`, the (n,) drawn lateral
        frequencies and the (n, 8) parameter rows.
    """
    omega, theta = draw_walkers(params, n, scenario.rng())
    if np.any(omega <= 0.0):
        raise ScenarioError(f"walker.frequency_sd {params.frequency_sd:g} drew a lateral "
                            "frequency at or below 0: make it smaller than frequency_mean / 4")
    surface = deck.surface_vector(scenario)
    extra = {}
    freeze = False
    if scenario.surface.kind == "span":
        where = deck.span_walkers(scenario, n, arrive)
        arrive, depart = where.arrive, where.depart
        freeze = where.crossing
        extra = {"positions": where.positions,
                 "initial": deck.initial_deck(scenario, surface), "frozen_off_span": freeze}
    arrive = np.zeros(n) if arrive is None else np.asarray(arrive, dtype=float)
    depart = np.full(n, math.inf) if depart is None else np.asarray(depart, dtype=float)
    p = np.empty((n, N_PARAMS))
    p[:, P_OMEGA] = omega
    p[:, P_COUPLING] = params.coupling
    p[:, P_ALPHA] = params.alpha
    p[:, P_FORCE] = params.force * weight
    p[:, P_DECK] = deck_frequency(scenario)
    p[:, P_ARRIVE] = arrive
    p[:, P_DEPART] = depart
    p[:, P_FREEZE] = 1.0 if freeze else 0.0
    on = arrive <= 0.0
    if freeze:  # the phase reached at arrival
        theta = np.where(on, theta, theta + omega * np.maximum(arrive, 0.0))
    states = np.column_stack([theta, on.astype(float)])
    first = np.where(on, depart, arrive)
    r = scenario.run
    run = deck.integrate(KERNELS, surface, states, p, first, r.duration,
                         r.timestep, r.sample_interval, 0, store_states=store_states,
                         session=session, **extra)
    return run, omega, p


def simulate(model, scenario, *, progress: bool = False):
    """Run ``scenario`` on its surface: crowd.groups oscillators of N/P walkers each, or
    with individual walkers (walkers.individual, ramp, arrivals) one oscillator per walker
    that joins the deck at its arrival (at a uniformly random phase: its phase ran freely
    until then) and leaves at its departure.

    The Result is in the lateral models' layout (:mod:`mjbridge.analytic.deck`) with the
    phase mapped as in :mod:`mjbridge.walkers.phase`: measures.order_parameter gives the step-phase
    order parameter |<exp(2 i Theta)>| and measures.lateral_order_parameter the source's
    R = |<exp(i Theta)>|; an individual walker's rows are NaN while it is off the deck.
    """
    _check(scenario)
    params = scenario.walker.params
    crowd = scenario.crowd
    individual = scenario.walkers.enabled
    if individual:
        arrive, depart = deck.schedule(scenario)
        n, weight = arrive.size, 1.0
    else:
        arrive = depart = None
        n, weight = crowd.groups, crowd.group_mass_factor
    run, omega, p = deck_run(scenario, params, n, weight, arrive=arrive, depart=depart,
                             session=checkpoint.session_for(scenario))
    d = scenario.biped.speed / scenario.biped.step_frequency  # step length [l0]
    f_step = omega / math.pi  # two footfalls per lateral cycle
    zeros = np.zeros((run.t.size, n))
    result = deck.assemble(
        scenario, run, engine="analytic", lateral=zeros, lateral_velocity=zeros,
        foot=zeros, height=np.ones(n), speed=d * f_step, step_frequencies=f_step,
        masses=np.full(n, weight * scenario.biped.pedestrian_mass),
        stats={"model": model.name})
    # forward progress: one stride (two steps) per lateral cycle
    result.body[:, :, 1] = d * run.states[:, :, S_THETA] / math.pi
    result.body[:, :, 4] = d * phase_rates(run, p) / math.pi
    if scenario.surface.kind == "span":  # progress along the span
        result.body[:, :, 1] = run.positions[None, :, 0] + run.positions[None, :, 1] \
            * run.t[:, None]
        result.body[:, :, 4] = run.positions[None, :, 1]
    if individual:
        depart = p[:, P_DEPART]  # on a span: where each walker passes y = L
        deck.mark_off_deck(result, run.states[:, :, S_ON] == 0.0,
                           run.final_states[:, S_ON] == 0.0, arrive, depart)
    return result


def oscillators_run(scenario, rows: np.ndarray, theta: np.ndarray, duration: float,
                    timestep: float, sample_interval: float):
    """Integrate oscillators of the given parameter ``rows`` (the declaration's layout), all on
    the deck throughout from phases ``theta``, with the scenario's deck; the walkers' states are
    not stored. Returns the :class:`~mjbridge.lateral.DeckRun`."""
    n = rows.shape[0]
    states = np.column_stack([theta, np.ones(n)])
    return deck.integrate(KERNELS, deck.surface_vector(scenario), states, rows,
                          np.full(n, math.inf), duration, timestep, sample_interval, 0,
                          store_states=False)
