"""The strip's Modelica scenario against the FMU: the stabilization field, x and theta locked.

Its own file: the longest rumoca run of the cross-check, so that it runs beside tests/fmu/test_modelica.py's
(each test file goes to one worker of ``pytest -n auto --dist loadfile``).
"""

from __future__ import annotations

import numpy as np
import pytest
import rumoca
from test_modelica import check_agreement

from co_sim.interop.modelica_check import MODELICA_ROOT, run_scenario


@pytest.fixture(scope="module")
def strip():
    return run_scenario("StripVectorField", session=rumoca.Session(roots=[str(MODELICA_ROOT.resolve())]))


def test_modelica_and_fmu_agree_on_the_strip(strip):
    check_agreement(strip)


def test_strip_field_keeps_x_and_theta_locked(strip):
    assert np.all(strip.modelica[:, 0] == strip.modelica[0, 0]) and np.all(strip.modelica[:, 2] == 0)
    assert strip.modelica[:, 1].max() > 9.5e-3 > strip.modelica[:, 1].min()  # it swings across the target
