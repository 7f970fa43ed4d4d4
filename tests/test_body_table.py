"""The bodies' comparison table (``mjbridge reproduce bodies``, ``paper.body_table``): the physics
its quick setting must show.

* **Engines agree.** The point mass is the same model on the MuJoCo engine (a registered body)
  and on the analytic engine, so its damping per walker at the deck frequency is one number: the
  two runs' values differ by far less than the stated error (the change of c when the measured
  window is halved, which bounds how well a 200-time-unit window measures c).
* **Massless reduction.** ``pelvis/massless`` (hips at the centre of mass, trunk weightless) is
  the point mass in the pelvis's machinery: the same trajectory to round-off. Its damping takes
  the momentum route of every body (``analysis.treadmill.momentum_coefficients``), the point
  mass's the force law's, and those two routes differ by the force law's trapezoid error over
  its stance forces at the default sampling, ~1.4 % (``tests/test_body_massless.py``: within
  2 %); so the two rows agree within 2 %.
* **N_crit by damping is the deck's damping over the walkers'.** The deck loses its damping at
  ``N = B / -c`` with ``B = 2 zeta omega M``; the table's first evaluation is the same run as
  its damping curve's point at the deck frequency (same scenario, frequency, amplitude), so the
  uncorrected N equals ``2 zeta omega M / -c`` with that c to round-off; each later evaluation
  measures c at the loaded deck's frequency ``f0 sqrt(M / (M + N m_add))`` of the one before,
  and the reported N is ``B / -c`` of the last.
"""

from __future__ import annotations

import math

import pytest

from mjbridge.analysis import critical as cr
from mjbridge.experiments.paper import BODY_COLUMNS, Context, body_table
from mjbridge.mujoco import bodies

QUICK = Context(quick=True)
FORCE_LAW_ROUTE = 0.02  # relative: the force law's trapezoid error against the momentum route


@pytest.fixture(scope="module")
def point_mass():
    return body_table(QUICK, ("point-mass",), columns=("damping", "critical damping"))


def test_point_mass_damping_is_the_analytic_engines(point_mass):
    mj = point_mass["rows"]["point-mass"]["damping"]
    assert [r["frequency_hz"] for r in mj] == [round(point_mass["fixed"]["deck"]["frequency_hz"],
                                                     6)]
    mj, an = mj[0], point_mass["point_mass_analytic"]
    assert mj["damping"] < 0.0 and not mj["fell"]  # the point mass feeds the deck
    assert abs(mj["damping"] - an["damping"]) <= min(mj["damping_error"], an["damping_error"])


def test_critical_crowd_by_damping_is_the_decks_damping_over_the_walkers(point_mass):
    row = point_mass["rows"]["point-mass"]
    deck = cr.millennium_deck()
    m, f0, zeta = deck.mass, deck.natural_frequency, deck.damping_ratio
    b = 2.0 * zeta * (2.0 * math.pi * f0) * m
    crit = row["critical"]["damping"]
    evals = crit["details"]["evaluations"]
    c0 = row["damping"][0]["damping"]
    assert evals[0]["damping"] == c0  # the same run as the curve's point
    assert crit["details"]["n_uncorrected"] == pytest.approx(b / -c0, rel=1e-12)
    n = b / -evals[0]["damping"]
    for prev, e in zip(evals, evals[1:], strict=False):
        want = f0 * math.sqrt(m / (m + n * prev["added_mass"]))
        assert e["frequency"] == pytest.approx(want, rel=1e-12)
        n = b / -e["damping"]
    assert crit["n_crit"] == pytest.approx(n, rel=1e-12)
    assert not crit["fell"]


def test_massless_pelvis_row_is_the_point_mass_row(point_mass):
    name = bodies.get("pelvis").massless().name
    t = body_table(QUICK, (name,), columns=("damping",))
    got, want = t["rows"][name]["damping"][0], point_mass["rows"]["point-mass"]["damping"][0]
    assert t["rows"][name]["body"] == name and not got["fell"]
    for k in ("damping", "added_mass_kg"):
        assert abs(got[k] - want[k]) < FORCE_LAW_ROUTE * abs(want[k])


def test_unknown_column_is_refused():
    with pytest.raises(Exception, match="unknown columns"):
        body_table(QUICK, ("point-mass",), columns=("damping", "colour"))
    assert "ramp" in BODY_COLUMNS
