"""twowheel: a training stack for a two-wheeled wheel-legged robot.

Installed, the repository's `envs/` and `train/` folders are `twowheel.envs` (the robot, its
analytic model, its tasks on MJX and C MuJoCo) and `twowheel.train` (controllers: training,
evaluation, export, the `twowheel` command). This file is the package's root; it sits at the
repository's top so the two folders stay where they are. Importing it changes nothing outside it.
"""
