"""Measured mean front arrival times: the observation file and a case's ``[observations]``.

Both use the same model, so ``mudsph score --observed obs.toml`` and a case's embedded
table accept exactly the same keys. The numbers are data (with their source), never code.
"""

from __future__ import annotations

from pathlib import Path

import pydantic
from pydantic import Field

from mudflow_cli.config.loading import TomlModel, format_validation_error, raise_checks, read_toml


class Observations(TomlModel):
    """Observed mean arrival times mu_k by gauge name (s) and the eq. 11 dispersion.

    sigma_k = relative_sigma * mu_k in I_N,k = exp(-(X_num,k - mu_k)^2 / (2 sigma_k^2)) (eq. 11).
    """

    source: str = Field(min_length=1, description="citation of the measurement")
    relative_sigma: float = Field(0.076, gt=0, description="sigma_k / mu_k in eq. 11 (-)")
    arrival_time: dict[str, float] = Field(min_length=1, description="mean arrival time by gauge name, s")

    @pydantic.field_validator("arrival_time")
    @classmethod
    def _positive_times(cls, value: dict[str, float]) -> dict[str, float]:
        problems = []
        for name, t in value.items():
            if not name:
                problems.append(((), "expected a non-empty gauge name as key", name))
            elif not t > 0:  # also rejects nan
                problems.append(((name,), "expected a time > 0 s", t))
        raise_checks("arrival_time", problems)
        return value


def load_observations(path: str | Path) -> Observations:
    """Read an observation file (top-level ``source``, ``relative_sigma``, ``[arrival_time]``)."""
    raw = read_toml(path)
    try:
        return Observations.model_validate(raw)
    except pydantic.ValidationError as exc:
        raise format_validation_error(exc, str(path), Observations) from None
