"""How a `BootsPlanner` is wired (`boots_trl/planners/boots.py`): ``from_env``,
``from_model_env`` and the MuJoCo evaluation's ``make_boots_planner`` give, on a fixed seed,
the actions and values they gave before the constructor took one transition (recorded at
commit 710f829, where it took ``dynamics``/``reward``/``done`` or a ``transition``); the old
arguments are one line naming the new way; the per-call state lives for one call; a missing
key is one line listing the keys present."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from tensordict import TensorDict

from boots_trl import keys
from boots_trl.keys import require_key
from boots_trl.planners import BootsPlanner, CallableTransition, CEMConfig
from tests.planners.helpers import LQR, LQR_STATES, lqr_done, lqr_model_env, tanh_actor

SMALL_CEM = CEMConfig(num_candidates=40, num_iterations=3, num_elites=8)


def _lqr_states(step: int) -> TensorDict:
    return TensorDict(
        {
            keys.OBSERVATION: LQR_STATES + 0.1 * step,
            keys.STEP_COUNT: torch.full((4, 1), step, dtype=torch.long),
        },
        [4],
    )


def _lqr_planner(name: str) -> BootsPlanner:
    lqr = LQR()
    model_env = lqr_model_env(lqr)
    common = dict(horizon=2, gamma=lqr.gamma, cem=SMALL_CEM, seed=0, compile=False)
    if name == "from_env_cem_noise":
        return BootsPlanner.from_env(
            model_env, lqr.dynamics, lqr.reward, lqr.q, policy=tanh_actor(-3.0, 3.0),
            done=lambda obs, action, next_obs: lqr_done(next_obs), method="cem_noise", **common,
        )  # fmt: skip
    if name == "from_env_cem_action":
        return BootsPlanner.from_env(
            model_env, lqr.dynamics, lqr.reward, lqr.q, method="cem_action", **common
        )
    return BootsPlanner.from_model_env(model_env, lqr.q, method="cem_action", **common)


def _mujoco_planner_and_states():
    """``make_boots_planner`` on HalfCheetah: a small seeded SAC agent and model."""
    from boots_trl.agents import SACConfig, make_sac
    from boots_trl.envs import make_mujoco_env
    from boots_trl.models import DynamicsConfig, make_dynamics_model
    from boots_trl.training.boots_eval import make_boots_planner
    from boots_trl.training.config import EvalConfig

    torch.manual_seed(0)
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    agent = make_sac(env, SACConfig(actor_cells=(8,), qvalue_cells=(8,)))
    model = make_dynamics_model(DynamicsConfig(kind="mlp", cells=(8,)), 18, 6).eval()
    eval_cfg = EvalConfig()
    planner_cfg = dataclasses.replace(eval_cfg.planner, horizon=2, cem=SMALL_CEM, compile=False)
    eval_cfg = dataclasses.replace(eval_cfg, planner=planner_cfg)
    planner = make_boots_planner("HalfCheetah", env, agent, model, eval_cfg, 0.99, seed=3)
    states = torch.randn(3, 18, generator=torch.Generator().manual_seed(1))
    return planner, states


CASES = ("from_env_cem_noise", "from_env_cem_action", "from_model_env", "make_boots_planner")


def run_case(name: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Actions ``[steps, M, d]`` and values ``[steps, M]`` of three consecutive calls."""
    if name == "make_boots_planner":
        planner, states = _mujoco_planner_and_states()
        tds = [
            TensorDict(
                {
                    keys.OBSERVATION: states + 0.05 * step,
                    keys.STEP_COUNT: torch.full((3, 1), step, dtype=torch.long),
                },
                [3],
            )
            for step in range(3)
        ]
    else:
        planner = _lqr_planner(name)
        tds = [_lqr_states(step) for step in range(3)]
    actions, values = [], []
    for td in tds:  # the warm start carries over between the calls
        out = planner(td)
        actions.append(out[keys.ACTION])
        values.append(out["boots", "value"].squeeze(-1))
    return torch.stack(actions), torch.stack(values)


# recorded on the pre-change code (commit 710f829): actions per call (rows: states), values
RECORDED = {
    "from_env_cem_noise": (
        [
            [
                [0.00911890604068245],
                [-0.5178467303969917],
                [0.012492448272075353],
                [1.253798852842109],
            ],
            [
                [-0.018795486969594617],
                [-0.6536604080323442],
                [0.06148084076605888],
                [1.2941158186031836],
            ],
            [
                [-0.021172176743610407],
                [-1.0416550325159144],
                [0.019671509939316958],
                [0.4770109564291044],
            ],
        ],
        [
            [-1.2500415772236895, -1.8127037496056655, -0.5000780306319152, -2.308355454365229],
            [-1.3701766351652123, -1.9835168143705166, -0.7218899468906507, -1.787260491579631],
            [-1.5302241305340314, -2.3194950665806804, -0.9801934841516462, -1.5470699414560258],
        ],
    ),
    "from_env_cem_action": (
        [
            [
                [-0.6348986810765311],
                [-0.07750898055510796],
                [-1.0846192420013456],
                [0.4729654715975727],
            ],
            [
                [-0.6162332914826976],
                [-0.3514591062223442],
                [-0.5227845814798011],
                [1.211293110069926],
            ],
            [
                [-0.159960069272431],
                [-1.454218515316972],
                [-1.9356592179387757],
                [0.06364775506323717],
            ],
        ],
        [
            [-5.091775351536253, -1.7353606535727377, -2.879376651709321, -2.628204046324055],
            [-5.95370065227153, -1.890803397600987, -4.362143254911423, -1.7785877027164956],
            [-7.828171461642653, -2.3994253613646714, -6.274226937298954, -1.766501175769377],
        ],
    ),
    "from_model_env": (
        [
            [
                [0.01330671675019443],
                [-0.07750898055510796],
                [0.009611913668531452],
                [0.4729654715975727],
            ],
            [
                [0.01289657943214681],
                [-0.3514591062223442],
                [-0.011729874381101568],
                [1.211293110069926],
            ],
            [
                [-0.07779465030008446],
                [-1.1260834084343405],
                [-0.001859571916239422],
                [0.06364775506323717],
            ],
        ],
        [
            [-1.250088534355335, -1.7353606535727377, -0.5000461944421857, -2.628204046324055],
            [-1.3700831608805248, -1.890803397600987, -0.7200687949764982, -1.7785877027164956],
            [-1.5330260038076562, -2.093249363750234, -0.9800017290038557, -1.766501175769377],
        ],
    ),
    "make_boots_planner": (
        [
            [
                [
                    0.78492671251297,
                    -0.6987681984901428,
                    0.38503795862197876,
                    0.9769985675811768,
                    0.47160473465919495,
                    -0.9179791212081909,
                ],
                [
                    -0.11711977422237396,
                    0.4253353476524353,
                    -0.2365466058254242,
                    0.32384437322616577,
                    0.5864815711975098,
                    -0.9681271910667419,
                ],
                [
                    0.7581952214241028,
                    -0.3206101953983307,
                    0.6457011699676514,
                    0.3431077301502228,
                    0.4286225736141205,
                    -0.8442851305007935,
                ],
            ],
            [
                [
                    0.9456815123558044,
                    -0.9210452437400818,
                    -0.7147997617721558,
                    -0.002120089251548052,
                    0.7094976305961609,
                    -0.8001264929771423,
                ],
                [
                    0.37604594230651855,
                    0.10999500751495361,
                    -0.9825142621994019,
                    0.7191866040229797,
                    0.8184674382209778,
                    -0.9909048676490784,
                ],
                [
                    0.530332088470459,
                    -0.9836395978927612,
                    -0.45232364535331726,
                    0.979046106338501,
                    -0.40760794281959534,
                    -0.852565348148346,
                ],
            ],
            [
                [
                    0.960611879825592,
                    0.4642591178417206,
                    -0.786448061466217,
                    0.7939383387565613,
                    0.27001953125,
                    -0.8672338128089905,
                ],
                [
                    0.7594820857048035,
                    0.8878914713859558,
                    -0.7707003951072693,
                    0.7905638813972473,
                    0.8214083909988403,
                    -0.8504584431648254,
                ],
                [
                    0.9566333293914795,
                    0.4527391195297241,
                    0.9667860269546509,
                    0.9969632029533386,
                    0.8131983280181885,
                    -0.44807034730911255,
                ],
            ],
        ],
        [
            [25.00495147705078, 13.957345962524414, 4.918104648590088],
            [25.335878372192383, 15.152406692504883, 5.4356231689453125],
            [27.056150436401367, 15.399948120117188, 6.156846523284912],
        ],
    ),
}


@pytest.mark.parametrize("name", CASES)
def test_wiring_gives_the_actions_it_gave_before(name):
    actions, values = run_case(name)
    expected_actions, expected_values = RECORDED[name]
    tolerance = dict(rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(
        actions.reshape(3, actions.shape[1], -1).double(),
        torch.tensor(expected_actions, dtype=torch.float64).reshape(3, actions.shape[1], -1),
        **tolerance,
    )
    torch.testing.assert_close(
        values.double(),
        torch.tensor(expected_values, dtype=torch.float64).reshape(values.shape),
        **tolerance,
    )


def test_from_env_plans_through_one_callable_transition():
    lqr = LQR()
    planner = BootsPlanner.from_env(
        lqr_model_env(lqr), lqr.dynamics, lqr.reward, lqr.q, horizon=1, cem=SMALL_CEM,
        compile=False,
    )  # fmt: skip
    assert isinstance(planner.transition, CallableTransition)
    assert planner.transition.dynamics == lqr.dynamics and planner.transition.done is None
    direct = BootsPlanner(
        CallableTransition(lqr.dynamics, lqr.reward), lqr.q,
        action_spec=lqr_model_env(lqr).full_action_spec_unbatched[keys.ACTION], horizon=1,
        cem=SMALL_CEM, compile=False,
    )  # fmt: skip
    assert direct.config == planner.config


@pytest.mark.parametrize("moved", ["dynamics", "reward", "done"])
def test_the_old_model_arguments_are_one_line_naming_the_new_way(moved):
    lqr = LQR()
    transition = CallableTransition(lqr.dynamics, lqr.reward)
    spec = lqr_model_env(lqr).full_action_spec_unbatched[keys.ACTION]
    with pytest.raises(TypeError) as raised:
        BootsPlanner(transition, lqr.q, action_spec=spec, **{moved: lqr.dynamics})
    message = str(raised.value)
    assert "\n" not in message and f"not ['{moved}']" in message
    assert "BootsPlanner.from_env(" in message and "from_model_env" in message
    assert "CallableTransition(dynamics, reward, done)" in message


def test_the_per_call_state_is_cleared_after_a_call_that_raises():
    planner = _lqr_planner("from_env_cem_action")
    states = _lqr_states(0)
    planner(states.clone())
    assert planner.model.root_steps is None and planner.model.finite == {}
    bad = states.clone()
    bad[keys.OBSERVATION][0, 0] = float("nan")
    with pytest.raises(ValueError, match="observation to plan from holds NaN"):
        planner(bad)
    assert planner.model.root_steps is None and planner.model.finite == {}
    with planner.model.planning(LQR_STATES, torch.zeros(4, 1, 1, dtype=torch.long)):
        assert planner.model.root_steps is not None and set(planner.model.finite)
    assert planner.model.root_steps is None


def test_require_key_names_where_and_lists_the_keys_present():
    td = TensorDict({"obs": torch.zeros(2, 1), "next": {"reward": torch.zeros(2, 1)}}, [2])
    assert require_key(td, ("next", "reward"), "x") is td["next", "reward"]
    with pytest.raises(KeyError) as raised:
        require_key(td, keys.OBSERVATION, "BootsPlanner's input")
    assert raised.value.args[0] == (
        "BootsPlanner's input has no 'observation'; keys present: [\"('next', 'reward')\", 'obs']"
    )
    planner = _lqr_planner("from_model_env")
    with pytest.raises(KeyError, match=r"BootsPlanner's input has no 'observation'; keys prese"):
        planner(TensorDict({"obs": LQR_STATES}, [4]))
