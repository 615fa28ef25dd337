"""`twowheel model`: the printed model and its JSON form."""

import json
import subprocess
import sys

import numpy as np


def run(*args):
    return subprocess.run([sys.executable, "-m", "twowheel", "model", *args], capture_output=True, text=True)


def test_json_has_the_interface_fields():
    out = run("--leg", "0.1", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert set(d) >= {"mjcf", "leg", "params", "state", "inputs", "A", "B", "K", "poles", "dt"}
    assert d["leg"] == 0.1 and len(d["state"]) == 6 and len(d["inputs"]) == 2
    assert np.shape(d["A"]) == (6, 6) and np.shape(d["B"]) == (6, 2) and np.shape(d["K"]) == (2, 6)
    assert max(np.hypot(*p) for p in d["poles"]) < 1  # discrete, stable
    # the filter's states: the robot's 6, the gyro's pitch- and yaw-rate biases, two constant loads
    assert d["estimate"][:6] == d["state"] and len(d["estimate"]) == 10
    assert np.shape(d["L"]) == (len(d["estimate"]), len(d["measurements"])) == (10, 7)
    assert len(d["estimator_poles"]) == 10 and max(np.hypot(*p) for p in d["estimator_poles"]) < 1


def test_leg_out_of_range_is_one_line_exit_2():
    out = run("--leg", "0.3")
    assert out.returncode == 2
    assert out.stdout == "" and len(out.stderr.strip().splitlines()) == 1 and "--leg" in out.stderr
