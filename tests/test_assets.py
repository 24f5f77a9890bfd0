"""robosuite is an asset source only: its MJCF files are located, never imported."""
import subprocess
import sys

import mujoco
import pytest

from mt3.errors import SimError
from mt3.sim import assets


def test_assets_are_located_without_importing_robosuite():
    code = ("import sys, mt3.sim.assets as a; a.arm_spec().compile(); "
            "print('robosuite' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_gripper_angles_are_radians_after_attach():
    # robosuite writes the 2F-85 finger range as "0 0.8" (radians); read as degrees it would
    # close to 0.8 deg and never grasp.
    model = assets.arm_spec().compile()
    lo, hi = model.joint(assets.GRIPPER_PREFIX + "finger_joint").range
    assert (lo, hi) == pytest.approx((0.0, 0.8))


def test_a_wrong_assets_override_names_the_directory(tmp_path, monkeypatch):
    monkeypatch.setenv("MT3_ROBOSUITE_ASSETS", str(tmp_path))
    with pytest.raises(SimError, match=str(tmp_path)):
        assets.robosuite_assets_dir()


def test_the_override_is_used(monkeypatch):
    real = assets.robosuite_assets_dir()
    monkeypatch.setenv("MT3_ROBOSUITE_ASSETS", str(real))
    assert assets.robosuite_assets_dir() == real
    assert isinstance(mujoco.MjSpec.from_file(str(real / "robots" / "sawyer" / "robot.xml")),
                      mujoco.MjSpec)
