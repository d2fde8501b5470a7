"""`OnlineRun` (`boots_trl/training/run.py`): updates a stop skipped are owed until
they are made."""

from __future__ import annotations


def test_updates_skipped_by_a_stop_are_owed_until_done():
    from types import SimpleNamespace

    from boots_trl.training.run import OnlineRun

    run = SimpleNamespace(state={"frames": 0}, cfg=SimpleNamespace(init_random_frames=100))
    run.count = lambda schedule, n=1: OnlineRun.count(run, schedule, n)
    done = 0
    for batch in range(8):  # 50 frames a batch at 1.5 updates per frame
        run.state["frames"] += 50
        owed = OnlineRun.due(run, "sac", 50, 1.5)
        made = owed if batch != 3 else owed // 3  # a stop during the fourth batch's updates
        run.count("sac", made)
        done += made
    assert done == 1.5 * (400 - 100)  # the fifth batch made up the third of the fourth's
    resumed = SimpleNamespace(state={"frames": 250}, cfg=run.cfg)  # a checkpoint without
    assert OnlineRun.due(resumed, "sac", 50, 1.0) == 50  # counters: assumed up to date
