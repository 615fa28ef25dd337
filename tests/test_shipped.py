"""The shipped balance run: evaluates, exports, and its torch policy balances in C MuJoCo."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch

from twowheel import envs  # noqa: F401  (registers the envs)
from twowheel.train.runs.policy_file import commands_to_actions

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "checkpoints" / "shipped-balance-cpu"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "policy.pt2"
    res = subprocess.run(
        [sys.executable, "-m", "twowheel", "export", str(SHIPPED), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return out


@pytest.mark.parametrize("seed", range(4))
def test_exported_shipped_policy_stays_upright_from_10_degrees_in_c_mujoco(exported, seed):
    policy, meta = load_with_torch(exported)
    env = gymnasium.make("TwoWheel-Balance-v0", init_pitch_deg=10.0)
    obs, _ = env.reset(seed=seed)
    start = np.array([0.0 if seed % 2 else 1.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0])  # +-10 deg exactly
    obs, _ = env.reset(seed=seed, options={"start": start})
    state = torch.zeros(1, meta["state_size"])  # the policy's last observations (meta["obs_history"])
    for _ in range(500):  # 10 s with noise, latency, randomization and pushes (the env's defaults)
        with torch.no_grad():
            commands, state = policy(torch.as_tensor(obs[None]), state)
        obs, _, fell, truncated, _ = env.step(commands_to_actions(meta, commands.numpy())[0])
        assert not fell
        if truncated:
            break


def load_with_torch(path: Path) -> tuple[torch.nn.Module, dict]:
    """The README's deployment snippet: the program and its metadata, with torch alone."""
    extra = {"meta.json": ""}
    with open(path, "rb") as f:
        policy = torch.export.load(f, extra_files=extra).module()
    return policy, json.loads(extra["meta.json"])


def test_readme_deployment_snippet_runs(exported):
    policy, meta = load_with_torch(exported)
    assert meta["obs_history"] == 4 and meta["state_size"] == 1 + 3 * meta["obs_size"]
    commands, state = policy(torch.zeros(1, meta["obs_size"]), torch.zeros(1, meta["state_size"]))
    assert commands.shape == (1, 4) and state.shape == (1, meta["state_size"]) and meta["ctrl_dt"] == 0.02


DRIVE_SCENARIOS = tuple(
    f"track_{s}" for s in ("speed_step", "speed_ramp", "yaw_rate_step", "height_change", "turn_at_speed")
)
TERRAIN_SCENARIOS = tuple(
    f"terrain_{s}"
    for s in ("side_slope_10deg", "side_slope_15deg", "ramp_up_10deg", "ramp_down_10deg", "bumps_2cm")
)
# The README's table of each shipped GPU run, row by row: (scenario cell, metric cell) -> the
# report's scenario and one metric per " / "-separated figure.
README_ROWS = {
    "shipped-balance": {
        ("tilt recovery 5-45 deg", "success / max tilt [deg]"): (
            "tilt_recovery",
            ("success_rate", "max_recoverable_tilt_deg"),
        ),
        ("tilt recovery", "settling time [s]"): ("tilt_recovery", ("settling_time_s",)),
        ("push along the heading 0.25-2 m/s", "success / max kick [m/s]"): (
            "push_forward",
            ("success_rate", "max_recovered_push_m_s"),
        ),
        ("push along the axle 0.25-2 m/s", "success / max kick [m/s]"): (
            "push_sideways",
            ("success_rate", "max_recovered_push_m_s"),
        ),
        ("standing 30 s", "drift / sway [m]"): ("standing_30s", ("drift_m", "sway_m")),
        ("standing 30 s", "pitch RMS [deg]"): ("standing_30s", ("pitch_rms_deg",)),
    },
    "shipped-drive": {
        ("speed step 0 -> 0.5 m/s", "speed RMSE [m/s] / overshoot"): (
            "track_speed_step",
            ("speed_rmse_m_s", "speed_overshoot"),
        ),
        ("speed ramp to 1 m/s", "speed RMSE [m/s]"): ("track_speed_ramp", ("speed_rmse_m_s",)),
        ("yaw-rate step 1 rad/s", "speed / yaw-rate RMSE"): (
            "track_yaw_rate_step",
            ("speed_rmse_m_s", "yaw_rate_rmse_rad_s"),
        ),
        ("height change while driving", "speed RMSE [m/s] / height RMSE [m]"): (
            "track_height_change",
            ("speed_rmse_m_s", "height_rmse_m"),
        ),
        ("turn at 0.5 m/s, 1 rad/s", "speed RMSE [m/s] / roll RMSE [deg]"): (
            "track_turn_at_speed",
            ("speed_rmse_m_s", "roll_rmse_deg"),
        ),
        ("all five", "success"): (DRIVE_SCENARIOS, ("success_rate",)),
    },
    "shipped-drive-terrain": {
        ("side slope 10 / 15 deg", "roll RMSE [deg]"): (
            ("terrain_side_slope_10deg", "terrain_side_slope_15deg"),
            ("roll_rmse_deg",),
        ),
        ("ramp up / down 10 deg", "speed RMSE [m/s]"): (
            ("terrain_ramp_up_10deg", "terrain_ramp_down_10deg"),
            ("speed_rmse_m_s",),
        ),
        ("bumps 2 cm", "speed RMSE [m/s]"): ("terrain_bumps_2cm", ("speed_rmse_m_s",)),
        ("bumps 4 cm", "success / speed RMSE [m/s]"): (
            "terrain_bumps_4cm",
            ("success_rate", "speed_rmse_m_s"),
        ),
        ("circles on a 10 deg slope", "roll RMSE [deg]"): ("terrain_turn_on_slope_10deg", ("roll_rmse_deg",)),
        ("slopes, ramps, 2 cm bumps", "success"): (TERRAIN_SCENARIOS, ("success_rate",)),
    },
}


def readme_table(run: str) -> dict[tuple[str, str], list[str]]:
    """The README's table under the eval command of `run`: (scenario, metric) -> [PPO, lqr, lqr-raw] cells."""
    text = (ROOT / "README.md").read_text()
    start = text.index(f"twowheel eval checkpoints/{run} lqr lqr-planar lqr-raw --suite")
    rows = {}
    for line in text[start:].split("\n\n", 2)[1].splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[(cells[0], cells[1])] = cells[2:]
    return rows


def _figures(cell: str) -> list[tuple[float, float]]:
    """(value, half a unit of its last printed digit) for each " / "-separated figure of a cell."""
    out = []
    for fig in cell.split(" / "):
        scale = 0.01 if fig.endswith("%") else 1.0
        digits = fig.rstrip("%").partition(".")[2]
        out.append((float(fig.rstrip("%")) * scale, 0.5 * 10.0 ** -len(digits) * scale))
    return out


@pytest.mark.parametrize("run", list(README_ROWS))
def test_readme_tables_are_the_shipped_reports(run):
    """Every figure of the README's table of a shipped run is its committed 16-episode C MuJoCo
    report's (PPO and `lqr` columns), so the README cannot drift from what the run measured."""
    report = json.loads((ROOT / "checkpoints" / run / "eval" / "report.json").read_text())
    assert report["meta"]["sim"] == "mujoco" and report["meta"]["episodes"] == 16
    table = readme_table(run)
    assert set(table) == set(README_ROWS[run])
    for row, (scenarios, metrics) in README_ROWS[run].items():
        scenarios = (scenarios,) if isinstance(scenarios, str) else scenarios
        for name, cell in zip((run, "lqr"), table[row]):
            results = report["results"][name]
            figures = [[results[sc][m] for sc in scenarios] for m in metrics]
            shown = _figures(cell)
            # one figure per scenario and metric, or one per metric for several scenarios: their worst
            flat = [f for fs in figures for f in fs]
            measured = flat if len(shown) == len(flat) else [min(f) for f in figures]
            for got, (value, half_unit) in zip(measured, shown, strict=True):
                assert abs(got - value) <= half_unit + 1e-9, (run, name, row, got, cell)


# What the README says of shipped-balance against `lqr` on the same episodes (its table): every
# tilt to 45 deg (lqr to 40), at least lqr's tilt and sideways-kick success, less drift; settling
# +15% and pitch RMS +42% on `lqr`'s. One episode per swept value here: the bars on the two it
# loses to `lqr` are those gaps with the one-episode spread (settling +7%, pitch +54% at this seed).
def test_shipped_balance_holds_to_lqr_as_the_readme_says(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "twowheel", "eval", "checkpoints/shipped-balance", "lqr"]
        + ["--episodes", "1", "--sim", "mujoco", "--out", str(tmp_path / "rep")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    results = json.loads((tmp_path / "rep" / "report.json").read_text())["results"]
    ppo, lqr = results["shipped-balance"], results["lqr"]
    assert (
        ppo["tilt_recovery"]["max_recoverable_tilt_deg"]
        == 45
        > lqr["tilt_recovery"]["max_recoverable_tilt_deg"]
    )
    for scenario in ("tilt_recovery", "push_forward", "push_sideways"):
        assert ppo[scenario]["success_rate"] >= lqr[scenario]["success_rate"], scenario
    push = "max_recovered_push_m_s"
    assert ppo["push_sideways"][push] >= lqr["push_sideways"][push]
    assert ppo["standing_30s"]["drift_m"] <= lqr["standing_30s"]["drift_m"]
    assert ppo["tilt_recovery"]["settling_time_s"] <= 1.25 * lqr["tilt_recovery"]["settling_time_s"]
    assert ppo["standing_30s"]["pitch_rms_deg"] <= 1.7 * lqr["standing_30s"]["pitch_rms_deg"]
