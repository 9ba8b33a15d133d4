"""`mudsph validate` states the resolution of the plug: h_stop = tau_c / (rho g sin theta) in
particles, with a warning below MIN_PARTICLES_PER_H_STOP (the paper's reading: a yielded layer
thinner than 2-3 dp locks: docs/laigle-coussot.md) or MIN_PARTICLES_PER_H_STOP_OPTIONS (the
defaults' wall closure and chord pairs)."""

from __future__ import annotations

import math

import pytest

from mudflow_cli.commands.validate import (MIN_PARTICLES_PER_H_STOP,
                                           MIN_PARTICLES_PER_H_STOP_OPTIONS, resolution_line)
from mudflow_cli.config.case import load_case
from sph_cases import tiny_flume_toml


def _case(tmp_path, **overrides):
    path = tmp_path / "case.toml"
    path.write_text(tiny_flume_toml())
    return load_case(path, {k.replace("__", "."): v for k, v in overrides.items()})


PAPER = {"numerics__wall_shear": "particles", "numerics__pair_viscosity": "harmonic"}


def test_h_stop_in_particles_and_the_warning_threshold(tmp_path):
    """The paper's reading: 3 particles per h_stop."""
    h_stop = 19.0 / (1410.0 * 9.81 * math.sin(math.atan(0.21)))          # 6.6835 mm
    coarse = resolution_line(_case(tmp_path, numerics__dp=0.003, **PAPER))
    assert f"h_stop = tau_c / (rho g sin theta) = {1e3 * h_stop:.3g} mm = 2.2 particles" in coarse
    assert f"Warning: below {MIN_PARTICLES_PER_H_STOP:g} particles per h_stop" in coarse
    assert f"dp <= {1e3 * h_stop / 3:.2g} mm" in coarse                    # 2.2 mm
    fine = resolution_line(_case(tmp_path, numerics__dp=0.002, **PAPER))
    assert "= 3.3 particles" in fine and "Warning" not in fine
    assert MIN_PARTICLES_PER_H_STOP == 3.0


def test_the_defaults_warn_below_two_particles_per_h_stop(tmp_path):
    """The wall closure with chord pairs (the defaults): the yielded layer moves within 4 % from
    2 dp deep on, so the warning starts below 2 particles per h_stop."""
    h_stop = 19.0 / (1410.0 * 9.81 * math.sin(math.atan(0.21)))
    assert "Warning" not in resolution_line(_case(tmp_path, numerics__dp=0.003))   # 2.2
    coarse = resolution_line(_case(tmp_path, numerics__dp=0.004))                # 1.7
    assert f"Warning: below {MIN_PARTICLES_PER_H_STOP_OPTIONS:g} particles per h_stop" in coarse
    assert f"dp <= {1e3 * h_stop / 2:.2g} mm" in coarse                          # 3.3 mm
    assert MIN_PARTICLES_PER_H_STOP_OPTIONS == 2.0


@pytest.mark.parametrize("overrides", [{"material__yield_stress": 0.0},
                                       {"geometry__slope": 0.0, "geometry__reservoir": "box",
                                        "geometry__reservoir_length": 0.3}])
def test_no_line_without_a_yield_stress_on_a_slope(tmp_path, overrides):
    assert resolution_line(_case(tmp_path, **overrides)) == ""


def test_the_cli_prints_it(tmp_path, capsys):
    from mudflow_cli.cli import main

    path = tmp_path / "case.toml"
    path.write_text(tiny_flume_toml())            # dp = 1 cm: 0.67 particles per h_stop
    with pytest.raises(SystemExit) as info:
        main(["validate", str(path)])
    assert info.value.code in (0, None)
    text = " ".join(capsys.readouterr().out.split())
    assert "= 0.67 particles (dp = 10 mm). Warning: below 2 particles per h_stop" in text
    assert "wall shear-stress closure (closure, eqs. WS1-WS4)" in text
    assert "Pair viscosity: the pair's own from its chord shear rate (eqs. PV1-PV3), divided by" in text
