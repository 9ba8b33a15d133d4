"""A CI-sized robustness campaign (benchmarks/robustness.py has the full one): a Sobol' design over
tau_c, K, n, slope and gate height, one case per Table 2 variant, on the tiny flume. Every run
must end ok: no leak through a wall, no density out of the band, no blow-up."""

import importlib.util
from pathlib import Path

import pytest

from sph_cases import tiny_flume_toml

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("robustness", ROOT / "benchmarks" / "robustness.py")
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)

CASES = robustness.design(12)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    path = tmp_path_factory.mktemp("robust") / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.4))
    return path


@pytest.mark.parametrize("overrides", CASES, ids=[c["case.name"] for c in CASES])
def test_every_design_case_ends_ok(base, overrides):
    r = robustness.run_case(base, overrides, dp=0.01, end_time=0.4)
    assert r["status"] == "ok", r["reason"]
    assert r["t"] >= 0.4 - 1e-9 or r["arrived"] == 3      # ran to the end (or the stop rule)
