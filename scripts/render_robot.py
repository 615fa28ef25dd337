"""Render the robot standing (keyframe `upright`, legs at 0.08 m) to a PNG, headless.

    python scripts/render_robot.py [--out docs/robot.png] [--leg 0.08]

The README's picture; also a quick look that body, legs and wheels join at every leg extension.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v3 as iio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from twowheel.envs import robot  # noqa: E402


def render(leg: float, width: int = 640, height: int = 480) -> np.ndarray:
    """[H, W, 3] uint8 frame of the robot upright with both legs at `leg` [m], seen from 3/4 front."""
    model = robot.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("upright").id)
    for name in robot.LEG_JOINTS:
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = leg
    data.qpos[2] += leg - 0.08  # the keyframe stands on legs at 0.08 m
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = data.xpos[model.body("base").id] - [0.0, 0.0, 0.12]
    cam.distance, cam.azimuth, cam.elevation = 1.3, 135.0, -15.0
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, cam)
        return renderer.render()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/robot.png")
    ap.add_argument("--leg", type=float, default=0.08, help="leg slide position [m], 0..0.15")
    args = ap.parse_args()
    iio.imwrite(args.out, render(args.leg))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
