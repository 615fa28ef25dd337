"""`lqr`: lqr-planar's wheels and the full model's LQR on the legs; one law on numpy, jax and torch."""

import functools

import numpy as np
import pytest
from one_law import step_three_backends
from torch_only import run_torch_only

from twowheel.envs import robot
from twowheel.train import controllers
from twowheel.train.controllers.export import export as write
from twowheel.train.eval.rollout import run_suite
from twowheel.train.eval.scenarios import suite
from twowheel.train.laws import full_lqr
from twowheel.train.runs import policy_file

SCENARIOS = {s.name: s for s in suite("all", 1)}


@functools.cache
def episode(name: str, controller: str = "lqr") -> tuple[dict, np.ndarray]:
    """(traces [T, 1], obs [T, OBS] float32) of one suite episode in C MuJoCo under `controller`."""
    ctrl, seen = controllers.load(controller), []

    def act(obs):
        seen.append(obs[0].astype(np.float32))
        return ctrl.act(obs)

    traces = run_suite([SCENARIOS[name]], act, "mujoco", 0, ctrl.reset)[name]
    assert not traces["fallen"].any()
    return traces, np.stack(seen)


def roll_deg(traces: dict, after_s: float) -> np.ndarray:
    """Roll [deg] of the episode from `after_s` on."""
    return np.rad2deg(traces["roll"][round(after_s / traces["dt"]) :, 0])


@pytest.mark.parametrize("height", [0.03, 0.075, 0.12])
def test_the_joint_law_is_block_diagonal_and_stable(height):
    design = full_lqr.joint_design(robot.legged_params(robot.load_model()), height, robot.CONTROL_DT)
    k = design["K"]  # [4, 11]: wheels over (x, pitch, yaw, v, pitch rate, yaw rate), legs over the rest
    legs = [3, 4, 8, 9, 10]
    planar = [0, 1, 2, 5, 6, 7]
    assert np.abs(k[np.ix_([0, 1], legs)]).max() == 0 and np.abs(k[np.ix_([2, 3], planar)]).max() == 0
    assert np.abs(k[2:, 4]).max() > 0 and np.abs(design["poles"]).max() < 1


def test_it_levels_a_side_slope_where_held_legs_do_not():
    full, _ = episode("terrain_side_slope_15deg")
    planar, _ = episode("terrain_side_slope_15deg", "lqr-planar")
    assert np.abs(roll_deg(full, 2.0)).mean() < 0.5
    assert np.abs(roll_deg(planar, 2.0)).mean() > 1.0  # its deadband (3 deg) leaves 1-2 deg


def test_it_leans_into_a_turn():
    traces, _ = episode("track_turn_at_speed")
    after = round(5.0 / traces["dt"])
    speed, yaw_rate = traces["speed"][after:, 0], traces["yaw_rate"][after:, 0]
    lean = np.rad2deg(-np.arctan(speed * yaw_rate / 9.81))  # turning left: left side down
    roll = roll_deg(traces, 5.0)
    assert lean.mean() < -2.0
    assert np.abs(roll - lean).mean() < 0.5


def test_it_holds_the_legs_on_level_ground():
    _, obs = episode("track_speed_step")
    legs = obs[50:, -2:]  # the last actions: the legs' targets, after the first second
    assert np.ptp(legs[:, 0] - legs[:, 1]) < 2e-3


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    path = tmp_path_factory.mktemp("lqr") / "lqr.pt2"
    write(controllers.load("lqr"), path)
    return path, policy_file.load(path)


def test_the_law_is_one_on_numpy_jax_and_torch_over_a_whole_episode(exported):
    """FullLQR.step on numpy (float64), jitted jax and the exported torch program (float32) over
    circles on a slope (the floor followed, the lean, the legs' feedback), within 1e-5."""
    module, meta = exported[1]
    obs = episode("terrain_turn_on_slope_10deg")[1][:, None]  # [T, 1, OBS]
    states, _ = step_three_backends(controllers.load("lqr").law, module, meta, obs)
    following = states[:, 0, full_lqr.PLANAR_STATE_SIZE + 3]
    assert (following > 0).sum() > 10  # the slope turning under the robot was followed


def test_the_export_matches_in_a_torch_only_process(exported, tmp_path):
    path, (_, meta) = exported
    assert meta["state_size"] == full_lqr.STATE_SIZE and meta["network"]["leg_lqr"]
    obs = episode("terrain_side_slope_10deg")[1]
    ref = controllers.load("lqr")
    ref.reset(1)
    actions = np.stack([ref.act(o[None].astype(np.float64))[0] for o in obs])
    commands = run_torch_only([path], obs[:, None], tmp_path)[str(path)][:, 0]  # state passed along
    np.testing.assert_allclose(
        policy_file.commands_to_actions(meta, commands), np.clip(actions, -1, 1), atol=1e-5
    )
