"""Why a refinement window stopped (``_continuous/diagnose.window_stop``): a solve out of steps
whose next step would change neither the objective (within the tolerance) nor any joint (by more
than ``SETTLED_M``) is ``settled`` and counts as converged; one still moving is ``max_steps``."""

import numpy as np
import pytest

from gaitjax._continuous import diagnose


def _stats(next_objective, next_joint_step, since=0, accepted=20):
    return {"since_accepted": since, "accepted": accepted, "next_objective": next_objective,
            "next_joint_step": next_joint_step}


@pytest.mark.parametrize("change, move, reason", [
    (3e-10, 4e-8, "settled"),              # the CI case: 300 steps, the next one 3e-8 % lower
    (-5e-6, 5e-5, "settled"),              # a step that would raise it a hair: still where it stops
    (3e-10, 2e-3, "max_steps"),            # the objective flat, a joint still moving by 2 mm
    (5e-4, 4e-8, "max_steps"),             # still falling by more than the tolerance
])
def test_a_solve_out_of_steps_settles_only_where_nothing_would_move(change, move, reason):
    o1 = 120.0
    stop = diagnose.window_stop(False, False, 300, 300, _stats(o1 * (1 - change), move), 500.0, o1, 0, 12, tol=1e-5)
    assert stop["reason"] == reason, stop
    assert stop["next_joint_step_mm"] == pytest.approx(1e3 * move)
    assert ("settled" in stop["detail"]) == (reason == "settled")
    by_group = np.ones(len(diagnose.GROUPS))
    block = diagnose.combine([stop], by_group, np.ones(12), np.full(12, 0.5))
    assert block["converged"] == (reason == "settled") and block["reason"] == reason


def test_settled_needs_the_last_step_and_ranks_between_converged_and_max_steps():
    o1 = 120.0
    tiny = _stats(o1, 1e-8)
    # stopped before its last step without optimistix's success is a failure, never settled
    assert diagnose.window_stop(False, False, 40, 300, tiny, 500.0, o1, 0, 12, tol=1e-5)["reason"] == "failed"
    assert diagnose.window_stop(True, False, 40, 300, tiny, 500.0, o1, 0, 12, tol=1e-5)["reason"] == "converged"
    # an old stats block without the joint step is never settled
    old = {k: v for k, v in tiny.items() if k != "next_joint_step"}
    assert diagnose.window_stop(False, False, 300, 300, old, 500.0, o1, 0, 12, tol=1e-5)["reason"] == "max_steps"
    stops = [diagnose.window_stop(c, False, k, 300, s, 500.0, o1, a, a + 12, tol=1e-5)
             for c, k, s, a in ((True, 40, tiny, 0), (False, 300, tiny, 12), (False, 300, _stats(100.0, 1e-8), 24))]
    assert [s["reason"] for s in stops] == ["converged", "settled", "max_steps"]
    ones = np.ones(len(diagnose.GROUPS))
    assert diagnose.combine(stops[:2], ones, np.ones(36), np.zeros(36))["reason"] == "settled"
    assert diagnose.combine(stops, ones, np.ones(36), np.zeros(36))["reason"] == "max_steps"
