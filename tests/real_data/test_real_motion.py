"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/model/test_motion.py that need it; that file's docstring says what is checked and against what."""


import numpy as np
import pytest
from conftest import shared_data

from lbmsk.errors import LbmskError
from lbmsk.io.motion import GAIT2392_HIP_OFFSET_M, hip_offset_from_osim


def test_hip_offset_from_osim_and_errors(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    np.testing.assert_allclose(hip_offset_from_osim(folder / "subject01_simbody.osim"), [-0.0724376, -0.0677245, 0.0855522], atol=1e-6)
    legacy = tmp_path / "old.osim"
    legacy.write_text("<OpenSimDocument><Model><BodySet><objects><Body name='femur_r'><Joint><CustomJoint name='hip_r'>"
                      "<parent_body>pelvis</parent_body><location_in_parent>-0.07 -0.066 0.083</location_in_parent>"
                      "</CustomJoint></Joint></Body></objects></BodySet></Model></OpenSimDocument>")
    np.testing.assert_allclose(hip_offset_from_osim(legacy), [-0.07, -0.066, 0.083])
    broken = tmp_path / "broken.osim"
    broken.write_text("<OpenSimDocument><Model>")
    with pytest.raises(LbmskError, match="broken.osim"):
        hip_offset_from_osim(broken)
    assert GAIT2392_HIP_OFFSET_M[2] > 0
