"""`boots_trl/training/boots_eval.py`: each ensemble planning mode builds the planner
it names."""

from __future__ import annotations

from tests.models.helpers import _model


def test_ensemble_planning_modes_build_the_planner_they_name():
    from boots_trl.training.boots_eval import ensemble_planning

    model = _model(num_members=5, num_elites=3)
    assert ensemble_planning(model, "mean") == (model, {})
    view, kwargs = ensemble_planning(model, "trajectory")
    assert view.prediction == "trajectory" and kwargs == {}
    view, kwargs = ensemble_planning(model, "lcb")
    assert kwargs == {"model_members": 3, "member_reduction": "lcb"}
    single = lambda obs, action: obs  # noqa: E731  (the oracle, a single model)
    assert ensemble_planning(single, "min") == (single, {})
