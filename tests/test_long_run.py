"""A long JOG (issue 6): 100 000 steps of 4 ms, minutes of operation, without drift.

The probe is jogged round a square in the developed view, 1 s per side (l, z, -l, -z at
2 cm/s), 99 times, then held for 4 s; h, alpha and the tilt are never jogged (the report's
four-entry command: tilt rate 0). At the end:

- the coordinates that were never jogged (h, alpha, tilt) are within 1e-6 of their start
  values;
- the jogged ones (l, z) are where the command put them (back at the start) up to the
  integration error of the command. A jogged coordinate is not fed back (its reference
  slides with it), so what the explicit Euler step loses on each jogged step stays; and
  when a coordinate is released, the controller may hold it a little off where it is (one
  step back, in the first version of the controller); while it is held and another one
  is jogged, it lags its reference by the tracking error of the feedback, and is jogged
  again from there. All are measured as they happen: the loss on each jogged step
  (|dx - xdot dt|, checked to be second order: a small fraction of the step), the error
  reported on the first held step after a release (at most one step) and the one on the
  last held step before the coordinate is jogged again (at most 1e-6). The end error
  must be exactly what they add up to, to 1e-6: the held phases, the null-space motion
  and the seam add nothing else.

About 10-20 s on 2 cores.
"""

from __future__ import annotations

import numpy as np
import pytest

import robin_pin

#: programs, pseudo-terminals, a browser or a long run: pytest -m integration
pytestmark = pytest.mark.integration

DT = 0.004
STEPS = 100_000
SIDE = 250  # steps per side of the square, 1 s
SPEED = 0.02  # m/s
HOLD = 1_000  # the last 4 s: nothing jogged


def test_hundred_thousand_steps_do_not_drift(full_robot):
    scenario = robin_pin.load_scenario("seed")
    # without the 3D safety layer: its joint acceleration limits would shorten the first
    # steps after each corner of the square (the command jumps there), which is not the
    # integration error of the step that is measured here
    controller = robin_pin.JogController(
        full_robot, scenario.pipe_radius, safety=None, **scenario.controller_options
    )
    sides = np.array(
        [[SPEED, 0, 0, 0], [0, SPEED, 0, 0], [-SPEED, 0, 0, 0], [0, -SPEED, 0, 0]], float
    )
    hold = np.zeros(4)
    dim = controller.dim  # l, z, h, alpha, tilt
    assert dim == 5
    q = full_robot.q0.copy()
    first = None
    commanded = np.zeros(dim)
    loss = np.zeros(dim)  # signed sum over jogged steps of dx - xdot dt
    released = np.zeros(dim)  # signed sum of the errors on the first held step after a jog
    resumed = np.zeros(dim)  # signed sum of the errors on the last held step before a jog
    worst_lag = 0.0  # largest |error| on the last held step before a jog
    worst_loss = 0.0  # largest |dx - xdot dt| / (|xdot| dt) of a jogged coordinate
    worst_release = 0.0  # largest |error| / (|xdot| dt) on a release
    previous_x, previous_xdot, previous_error = None, np.zeros(dim), np.zeros(dim)
    for k in range(STEPS):
        command = sides[(k // SIDE) % 4] if k < STEPS - HOLD else hold
        step = controller.step(q, command, DT)
        xdot = np.append(command, 0.0)  # what the controller does with it: the tilt held
        if first is None:
            first = step.x.copy()
        if previous_x is not None:
            jogged = previous_xdot != 0.0
            miss = step.x - previous_x - previous_xdot * DT
            loss[jogged] += miss[jogged]
            if jogged.any():
                worst_loss = max(worst_loss, float(np.max(np.abs(miss[jogged]))) / (SPEED * DT))
        release = (previous_xdot != 0.0) & (xdot == 0.0)
        released[release] += step.error[release]
        if release.any():
            worst_release = max(worst_release, float(np.max(np.abs(step.error[release]))))
        resume = (previous_xdot == 0.0) & (xdot != 0.0) & (k > 0)
        resumed[resume] += previous_error[resume]
        if resume.any():
            worst_lag = max(worst_lag, float(np.max(np.abs(previous_error[resume]))))
        commanded += xdot * DT
        previous_x, previous_xdot, previous_error = step.x, xdot, step.error
        q = step.q
    last = controller.task_coordinates(q, previous=previous_x)

    assert np.all(np.isfinite(q))
    assert np.all(q >= controller.lower) and np.all(q <= controller.upper)
    # never jogged: h, alpha and the tilt back within 1e-6 (held by feedback for 400 s)
    np.testing.assert_allclose(last[2:], first[2:], rtol=0, atol=1e-6)
    # jogged: the explicit Euler step is second order, a small part of each step, and a
    # release holds the coordinate at most one step off
    assert worst_loss < 5e-4, worst_loss
    assert worst_release <= SPEED * DT * (1 + 1e-3), worst_release
    assert worst_lag <= 1e-6, worst_lag
    assert np.all(np.abs(commanded[:2]) < 1e-9)  # the script closes the square
    # the end error of l and z is what the jogged steps lost, the releases left and the
    # held coordinates lagged (and still lag, after the last hold: previous_error)
    end_error = last[:2] - (first[:2] + commanded[:2])
    accounted = loss + released - resumed - previous_error
    np.testing.assert_allclose(end_error, accounted[:2], rtol=0, atol=1e-6)
