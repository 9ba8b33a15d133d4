"""User input: case and observation files (TOML) as validated pydantic models.

See docs/case-file.md for every key. Bad input raises mudflow_cli.errors.UserError.
"""

from mudflow_cli.config.case import CaseConfig, case_sha256, case_to_toml, load_case, validate_case
from mudflow_cli.config.loading import apply_overrides, format_validation_error, read_toml
from mudflow_cli.config.observations import Observations, load_observations

__all__ = [
    "CaseConfig",
    "Observations",
    "apply_overrides",
    "case_sha256",
    "case_to_toml",
    "format_validation_error",
    "load_case",
    "load_observations",
    "read_toml",
    "validate_case",
]
