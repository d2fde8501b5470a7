"""MuJoCo's console and log file (``envs/mujoco_log.py``): gymnasium's ``settotalmass``
warning dropped by its message, every other warning kept, no ``MUJOCO_LOG.TXT`` in the
current folder."""

from __future__ import annotations

import mujoco
import numpy as np

from boots_trl.envs import make_mujoco_env, mujoco_log

UNSTABLE = "Nan, Inf or huge value in QVEL"


def test_the_settotalmass_warning_is_dropped_and_the_others_are_kept(tmp_path, capfd):
    seen: list[str] = []

    def spy(message: str) -> None:
        seen.append(message)
        mujoco_log.on_mujoco_warning(message)

    previous = mujoco_log.mujoco_log_path()
    mujoco.set_mju_user_warning(spy)
    try:
        log = mujoco_log.set_mujoco_log_dir(tmp_path / "logs")
        make_mujoco_env("HalfCheetah")  # gymnasium's XML: <compiler settotalmass=...>
        xml = '<mujoco><worldbody><body><joint/><geom size="0.1"/></body></worldbody></mujoco>'
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        data.qvel[0] = np.nan
        mujoco.mj_step(model, data)  # a warning a user can act on
    finally:
        mujoco_log.set_mujoco_log_dir(previous.parent)
        mujoco_log.quiet_mujoco()
    assert any(m.startswith(mujoco_log.DROPPED_WARNING) for m in seen)  # it fired: dropped
    printed = capfd.readouterr()
    assert "settotalmass" not in printed.out + printed.err
    assert f"WARNING: {UNSTABLE}" in printed.err
    assert UNSTABLE in log.read_text() and "settotalmass" not in log.read_text()
    assert not (tmp_path / mujoco_log.LOG_FILE).exists()  # the tests run in tmp_path
