"""The feedback controller: what the biped senses -> planned next foot and push-off impulse.

This is the one controller of mjbridge (paper, Methods; MODEL.md, Step cycle 1). It imports no
engine: the analytic engine compiles :func:`sense` and :func:`plan` as they are (plain float
arithmetic, so numba can compile them), and the MuJoCo engine calls them through
:class:`Controller`.

At the measurement event the biped senses

* ``x_err  = x - x_ref``, with ``x_ref = xf + X`` (stance foot, earth position) or the walking line
  ``x_line + X``;
* ``xd_err = xdot - w * Xdot`` (w = 1/2: the mean of the velocity error relative to earth and to
  the surface);
* ``yd_err = ydot - ydot_nominal`` (the nominal forward velocity at that instant, V_mid at
  mid-stance).

and plans, in the surface frame,

* ``xf_new = base_x + k2 * x_err + k3 * xd_err``,
* ``yf_new = base_y + k1 * yd_err``,
* ``I = I_nominal + k4 * yd_err``,

where ``base`` is the nominal next foot: the stance foot shifted one step length forward, or the
body's surface-frame position shifted by the nominal body-to-next-foot offset.
"""

from __future__ import annotations

from dataclasses import dataclass

from mjbridge.params import ControllerOptions, Gains

# Integer codes of the options, as the compiled engine needs them.
X_REF_STANCE_FOOT = 0
X_REF_WALKING_LINE = 1
FOOT_REF_STANCE_FOOT = 0
FOOT_REF_BODY = 1


def sense(
    body_x: float,
    body_xd: float,
    body_yd: float,
    foot_x: float,
    line_x: float,
    surface_x: float,
    surface_xd: float,
    nominal_yd: float,
    velocity_weight: float,
    x_reference: int,
) -> tuple[float, float, float]:
    """Errors the biped perceives at the measurement event.

    Args:
        body_x: lateral body position, earth frame [l0].
        body_xd: lateral body velocity, earth frame [sqrt(g l0)].
        body_yd: forward body velocity [sqrt(g l0)].
        foot_x: lateral stance-foot position, surface frame [l0].
        line_x: lateral position of the biped's walking line, surface frame [l0].
        surface_x: surface displacement X [l0].
        surface_xd: surface velocity dX/dt [sqrt(g l0)].
        nominal_yd: nominal forward velocity at this instant of the step [sqrt(g l0)].
        velocity_weight: w [1].
        x_reference: ``X_REF_STANCE_FOOT`` or ``X_REF_WALKING_LINE``.

    Returns:
        ``(x_err, xd_err, yd_err)`` [l0, sqrt(g l0), sqrt(g l0)].
    """
    ref = foot_x if x_reference == X_REF_STANCE_FOOT else line_x
    x_err = body_x - (ref + surface_x)
    xd_err = body_xd - velocity_weight * surface_xd
    yd_err = body_yd - nominal_yd
    return x_err, xd_err, yd_err


def plan(
    x_err: float,
    xd_err: float,
    yd_err: float,
    base_x: float,
    base_y: float,
    push_nominal: float,
    k1: float,
    k2: float,
    k3: float,
    k4: float,
) -> tuple[float, float, float]:
    """Next foot (surface frame) and push-off impulse from the sensed errors.

    Args:
        x_err, xd_err, yd_err: output of :func:`sense`.
        base_x, base_y: the nominal next foot, surface frame [l0] (see :func:`nominal_base`).
        push_nominal: nominal push-off impulse per unit mass [sqrt(g l0)].
        k1, k2, k3, k4: gains.

    Returns:
        ``(foot_x, foot_y, push_off)`` [l0, l0, sqrt(g l0) per unit mass].
    """
    foot_x = base_x + k2 * x_err + k3 * xd_err
    foot_y = base_y + k1 * yd_err
    push = push_nominal + k4 * yd_err
    return foot_x, foot_y, push


def nominal_base(
    foot_x: float,
    foot_y: float,
    body_x_surface: float,
    body_y: float,
    step_length: float,
    nominal_y_rel: float,
    foot_reference: int,
) -> tuple[float, float]:
    """The nominal next foot, surface frame [l0].

    Args:
        foot_x, foot_y: stance foot, surface frame [l0].
        body_x_surface: lateral body position in the surface frame, x - X [l0].
        body_y: forward body position [l0].
        step_length: nominal step length d [l0].
        nominal_y_rel: nominal body position ahead of the stance foot at this instant [l0]
            (0 at mid-stance, d/2 at the end of the step).
        foot_reference: ``FOOT_REF_STANCE_FOOT`` or ``FOOT_REF_BODY``.
    """
    if foot_reference == FOOT_REF_STANCE_FOOT:
        return foot_x, foot_y + step_length
    return body_x_surface, body_y + step_length - nominal_y_rel


def option_codes(options: ControllerOptions) -> tuple[int, int]:
    """Integer codes ``(x_reference, foot_reference)`` of the formulation options."""
    x_ref = X_REF_STANCE_FOOT if options.x_error_reference == "stance_foot" else X_REF_WALKING_LINE
    foot_ref = FOOT_REF_STANCE_FOOT if options.foot_reference == "stance_foot" else FOOT_REF_BODY
    return x_ref, foot_ref


@dataclass(frozen=True)
class Sensed:
    """What one biped senses at its measurement event (earth frame unless stated).

    Attributes:
        body_x, body_y: body position [l0].
        body_xd, body_yd: body velocity [sqrt(g l0)].
        foot_x, foot_y: stance foot, surface frame [l0].
        line_x: walking line, surface frame [l0].
        surface_x: surface displacement [l0].
        surface_xd: surface velocity [sqrt(g l0)].
    """

    body_x: float
    body_y: float
    body_xd: float
    body_yd: float
    foot_x: float
    foot_y: float
    line_x: float
    surface_x: float
    surface_xd: float


@dataclass(frozen=True)
class Plan:
    """The controller's decision: next foot (surface frame, [l0]) and push-off [sqrt(g l0)]."""

    foot_x: float
    foot_y: float
    push_off: float


class Controller:
    """The paper's controller for one biped, for engines that run in Python.

    Args:
        gains: the four gains.
        options: formulation options.
    """

    def __init__(self, gains: Gains, options: ControllerOptions):
        self.gains = gains
        self.options = options
        self._x_ref, self._foot_ref = option_codes(options)

    def step(
        self,
        sensed: Sensed,
        step_length: float,
        push_nominal: float,
        nominal_yd: float,
        nominal_y_rel: float,
        nominal_x_rel: float = 0.0,
        nominal_xd: float = 0.0,
        lateral_step: float = 0.0,
    ) -> Plan:
        """Plan the next step.

        The last three arguments describe a nominal gait that is not planar (a body model with
        hip width sways laterally and steps to alternate sides); they are 0 for the paper's
        biped. The errors are then taken from that nominal orbit, ``x_err - nominal_x_rel`` and
        ``xd_err - nominal_xd``, and the nominal next foot is ``lateral_step`` to the side of
        :func:`nominal_base`'s, so that the nominal gait has zero errors and is a fixed point.

        Args:
            sensed: the biped's sensed state.
            step_length: this biped's nominal step length d [l0].
            push_nominal: its nominal push-off per unit mass [sqrt(g l0)].
            nominal_yd: nominal forward velocity at the measurement instant [sqrt(g l0)].
            nominal_y_rel: nominal body position ahead of the stance foot at that instant [l0].
            nominal_x_rel: nominal lateral body position relative to the stance foot (or walking
                line) at that instant [l0].
            nominal_xd: nominal lateral body velocity at that instant [sqrt(g l0)].
            lateral_step: nominal lateral offset of the next foot from the stance foot [l0].
        """
        x_err, xd_err, yd_err = sense(
            sensed.body_x, sensed.body_xd, sensed.body_yd, sensed.foot_x, sensed.line_x,
            sensed.surface_x, sensed.surface_xd, nominal_yd, self.options.velocity_weight,
            self._x_ref,
        )
        base_x, base_y = nominal_base(
            sensed.foot_x, sensed.foot_y, sensed.body_x - sensed.surface_x, sensed.body_y,
            step_length, nominal_y_rel, self._foot_ref,
        )
        fx, fy, push = plan(x_err - nominal_x_rel, xd_err - nominal_xd, yd_err,
                            base_x + lateral_step, base_y, push_nominal, *self.gains.as_tuple())
        return Plan(fx, fy, push)
