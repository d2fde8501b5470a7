"""TensorDict keys used across boots_trl (declared once; modules take them as arguments)."""

from __future__ import annotations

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
