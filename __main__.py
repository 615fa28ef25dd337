"""The `twowheel` command: `python -m twowheel`, and the installed script (pyproject.toml) calls `main`."""

import os
import sys


def main() -> int:
    """Run the command line (train/cli.py); it renders headless (eval --video) unless the user chose
    a GL backend. mujoco reads MUJOCO_GL once, when it is first imported, and the command's modules
    import it: so the default is set here, before them, and importing the library sets nothing."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from .train import cli  # after MUJOCO_GL: cli's modules import mujoco

    return cli.main()


if __name__ == "__main__":
    sys.exit(main())
