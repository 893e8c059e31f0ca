"""The instance layer seen through the FMI 2.0 adapter: log categories, and the same checks as FMI 3.0."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import BUILD, ROOT

from co_sim import FMIError, Plant


def _steps(log):
    return [line for line in log if re.search(r"\bstep to t = ", line)]


def test_fmi2_unknown_log_category_is_refused_with_its_name():
    with Plant("strip") as p:
        with pytest.raises(FMIError) as info:
            p.call("setDebugLogging", True, ["logIntegrator", "logEverything"])
        assert info.value.status == 3
        assert any('fmi2SetDebugLogging: unknown log category "logEverything"' in line for line in info.value.log)
        p.reset()
        p.step(np.ones(38))
        assert _steps(p.log) == []  # the refused call switched nothing on


def test_fmi2_disabled_category_is_not_logged_and_enabled_one_is():
    with Plant("strip") as p:
        p.call("setDebugLogging", True, ["logEvents"])
        p.reset()
        p.step(np.ones(38))
        assert _steps(p.log) == []
        assert any("initialized at t = 0 s" in line for line in p.log)
        p.call("setDebugLogging", True, ["logIntegrator"])
        p.step(np.ones(38))
        assert len(_steps(p.log)) == 1
        p.call("setDebugLogging", True, ["logAll"])  # logAll: every category
        p.step(np.ones(38))
        assert len(_steps(p.log)) == 2
        p.call("setDebugLogging", False, [])
        p.step(np.ones(38))
        assert len(_steps(p.log)) == 2


def test_fmi2_errors_are_logged_with_logging_off():
    with Plant("strip") as p:
        p.reset()
        with pytest.raises(FMIError) as info:
            p.call("doStep", 3.0, 0.01)
        assert any("fmi2DoStep: currentCommunicationPoint = 3 s is not the FMU's time 0" in line
                   for line in info.value.log)


@pytest.mark.parametrize("fmu", ["fmu/strip", "fmi3/fmu/strip"])
def test_each_fmu_ships_the_instance_layer(fmu):
    sources = BUILD / fmu / "sources"
    src = ROOT / "fmu_build" / "src"
    for name in ("instance.c", "instance.h"):
        assert (sources / name).read_bytes() == (src / name).read_bytes()
    wrapper = (sources / ("fmi2_wrapper.c" if "fmi3" not in fmu else "fmi3_wrapper.c")).read_text()
    # the adapters hold masks and type mappings, not a second copy of the snapshot or serialization code
    for duplicate in ("airjet_checksum", "airjet_advance", "SerialHeader", "typedef struct {"):
        assert duplicate not in wrapper, duplicate
