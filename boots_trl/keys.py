"""TensorDict keys used across boots_trl (declared once; modules take them as arguments),
and :func:`require_key`, the one way a module reads a key it cannot do without."""

from __future__ import annotations

from typing import Any

OBSERVATION = "observation"
ACTION = "action"
REWARD = "reward"
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"
STEP_COUNT = "step_count"
ACTION_VALUE = "action_value"
STATE_ACTION_VALUE = "state_action_value"
VALUE_TARGET = "value_target"  # TorchRL's value estimators' name for the TD target
# SAC's batch means of Q(s, a) over both critics and of the TD target (loss output, logged)
Q_VALUE = "q_value"
Q_TARGET = "q_target"
NEXT = "next"
# full simulator state (qpos, qvel[, qacc_warmstart]) carried for oracle dynamics (MuJoCo)
SIM_STATE = "sim_state"


def require_key(tensordict: Any, key: Any, where: str) -> Any:
    """``tensordict[key]``, or a ``KeyError`` naming ``where`` it was looked for and listing
    the keys present (e.g. ``"BootsPlanner's input has no 'observation'; keys present:
    ['obs']"``)."""
    value = tensordict.get(key, None)
    if value is None:
        present = sorted(map(str, tensordict.keys(include_nested=True, leaves_only=True)))
        raise KeyError(f"{where} has no {key!r}; keys present: {present}")
    return value
