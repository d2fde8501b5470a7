"""`OnlineRun` and `RunState` (`boots_trl/training/run.py`): updates a stop skipped are owed
until they are made; the run state reads and writes the checkpoint's JSON object, older
checkpoints' included."""

from __future__ import annotations

import pytest

from boots_trl.training.run import OnlineRun, RunState


def test_updates_skipped_by_a_stop_are_owed_until_done():
    from types import SimpleNamespace

    run = SimpleNamespace(state=RunState(), cfg=SimpleNamespace(init_random_frames=100))
    run.count = lambda schedule, n=1: OnlineRun.count(run, schedule, n)
    done = 0
    for batch in range(8):  # 50 frames a batch at 1.5 updates per frame
        run.state.frames += 50
        owed = OnlineRun.due(run, "sac", 50, 1.5)
        made = owed if batch != 3 else owed // 3  # a stop during the fourth batch's updates
        run.count("sac", made)
        done += made
    assert done == 1.5 * (400 - 100)  # the fifth batch made up the third of the fourth's
    resumed = SimpleNamespace(state=RunState(frames=250), cfg=run.cfg)  # a checkpoint without
    assert OnlineRun.due(resumed, "sac", 50, 1.0) == 50  # counters: assumed up to date
    assert resumed.state.schedule_updates == {"sac": 100}


def test_run_state_round_trips_the_checkpoint_form_older_ones_included():
    fresh = {"frames": 0, "updates": 0, "evals": 0, "episodes": 0}  # what a fresh run saves
    assert RunState().to_dict() == fresh
    written = {  # a SAC run after the warm-up, and an MBPO run's model rounds
        **fresh, "frames": 200, "updates": 100, "updates_sac": 100, "updates_model": 20,
        "warmed_up": True, "model_rounds": 3, "train_seconds": 12.5,
    }  # fmt: skip
    state = RunState.from_dict(written)
    assert state.schedule_updates == {"sac": 100, "model": 20} and state.model_rounds == 3
    assert state.to_dict() == written
    # saved before the schedule counters, the warm-up flag and MBPO's rounds existed
    older = RunState.from_dict({"frames": 300, "updates": 200, "evals": 3, "episodes": 1})
    assert older == RunState(frames=300, updates=200, evals=3, episodes=1)
    assert not older.warmed_up and older.model_rounds is None and not older.schedule_updates
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['step'\]; valid: .*'frames'"):
        RunState.from_dict({**fresh, "step": 3})
    target = RunState()
    target.restore(state)  # in place: the run and its checkpoint hold the same object
    assert target == state and target.schedule_updates is not state.schedule_updates
