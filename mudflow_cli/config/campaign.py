"""Campaign files: a base case, a grid and/or named variants -> a list of validated runs.

A campaign (docs/campaigns.md, /work/shared/CASE-FORMAT.md) is

    [campaign]  name, base (path relative to the campaign file), workers = 2, description
    [grid]      "dotted.key" = [v1, v2, ...]     Cartesian product, in file order
    [[variant]] name = "...", "dotted.key" = value, ...
    [observations]  optional, same table as a case's; replaces the base case's

and expands to variants x grid points (either may be absent). Every expanded run is validated
as a case here, so a bad override is reported at load time naming the campaign file, the
variant / grid key and the case error. No simulation, no I/O beyond reading the two TOML files.
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ConfigDict, Field, ValidationError, field_validator

from mudflow_cli.config.case import CaseConfig, case_sha256, validate_case
from mudflow_cli.config.loading import (
    TomlModel,
    apply_overrides,
    format_validation_error,
    raise_checks,
    read_toml,
)
from mudflow_cli.config.observations import Observations
from mudflow_cli.errors import UserError

RUN_ID_LENGTH = 16          # hex digits of case_sha256 naming a run directory
# coordinate names the merged dataset already uses; a grid key may not take them
RESERVED_NAMES = frozenset({"run", "run_id", "variant", "gauge", "time", "gauge_x",
                            "arrival_time", "depth", "status", "status_reason", "steps",
                            "wall_time_s", "simulated_time_s", "case_toml",
                            "observed_arrival_time"})

Scalar = bool | int | float | str


class CampaignSection(TomlModel):
    """``[campaign]``: what to run and with how many worker processes."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")  # used in file names
    base: str = Field(min_length=1)   # base case file, relative to the campaign file
    workers: int = Field(2, ge=1)     # worker processes (loky); each run uses 1 thread
    description: str = ""


class VariantSection(TomlModel):
    """``[[variant]]``: a name and any number of ``"dotted.key" = value`` case overrides
    (checked when applied to the base case)."""

    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")

    @property
    def overrides(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class CampaignFile(TomlModel):
    """The campaign file as written (before expansion)."""

    campaign: CampaignSection
    grid: dict[str, list[Scalar]] = Field(default_factory=dict)
    variant: list[VariantSection] = Field(default_factory=list)
    observations: Observations | None = None   # replaces the base case's [observations]

    @field_validator("grid")
    @classmethod
    def _grid_lists(cls, grid: dict[str, list[Scalar]]) -> dict[str, list[Scalar]]:
        problems = []
        for key, values in grid.items():
            if not values:
                problems.append(((f'"{key}"',), "expected a non-empty list of values", values))
            elif len(set(map(repr, values))) != len(values):
                problems.append(((f'"{key}"',), "expected distinct values", values))
        raise_checks("grid", problems)
        return grid

    @field_validator("variant")
    @classmethod
    def _unique_variants(cls, variants: list[VariantSection]) -> list[VariantSection]:
        first: dict[str, int] = {}
        problems = []
        for i, v in enumerate(variants):
            j = first.setdefault(v.name, i)
            if j != i:
                problems.append(((i, "name"), f"expected a name no other variant has "
                                              f"(also variant[{j}].name)", v.name))
        raise_checks("variant", problems)
        return variants


@dataclass(frozen=True)
class RunSpec:
    """One expanded run: which variant and grid point, and the validated case it gives."""

    index: int                      # position in the campaign's run order
    variant: str                    # variant name, "" when the campaign has no variants
    params: dict[str, Scalar]       # grid key (dotted) -> value, {} without a grid
    case: CaseConfig
    sha256: str                     # case_sha256(case), full hex

    @property
    def run_id(self) -> str:
        """Run directory name: the first 16 hex digits of the case hash."""
        return self.sha256[:RUN_ID_LENGTH]


@dataclass
class CampaignConfig:
    """A loaded campaign: the file model, where it came from, and its expanded runs."""

    spec: CampaignFile
    path: Path                      # the campaign file
    base_path: Path                 # the base case file (resolved)
    toml_text: str                  # campaign file verbatim (for the merged dataset)
    overrides: list[str] = field(default_factory=list)   # --set as given
    runs: list[RunSpec] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.spec.campaign.name

    @property
    def grid_keys(self) -> list[str]:
        return list(self.spec.grid)

    @property
    def coordinate_names(self) -> dict[str, str]:
        return grid_coordinate_names(self.grid_keys)


def grid_coordinate_names(keys: list[str]) -> dict[str, str]:
    """Grid key -> coordinate name on ``run``: the last component of the dotted key, or the
    whole key with ``.`` -> ``_`` when two keys share a last component (or it is reserved)."""
    last = [k.split(".")[-1] for k in keys]
    names = {}
    for key, short in zip(keys, last):
        clash = last.count(short) > 1 or short in RESERVED_NAMES or not short.isidentifier()
        names[key] = key.replace(".", "_") if clash else short
    return names


def _split_overrides(overrides: list[str]) -> tuple[list[str], list[str]]:
    """--set items -> (those for the campaign file: ``campaign.*``, those for the base case)."""
    own, case = [], []
    for item in overrides:
        key = item.split("=", 1)[0].strip()
        (own if key.split(".")[0] == "campaign" else case).append(item)
    return own, case


def _rewrap(err: UserError, context: str) -> list[str]:
    """Lines of a case error raised under source ``context`` (already prefixed), kept as is."""
    return [line if line.startswith(context) else f"{context}: {line}" for line in err.lines]


def _validate(raw: dict, source: str, overridden: list[str] = ()) -> CaseConfig:
    return validate_case(raw, source, overridden)


def load_campaign(path: str | Path, overrides: list[str] | None = None) -> CampaignConfig:
    """Read, validate and expand a campaign file.

    ``overrides`` are ``--set key=value`` items: ``campaign.*`` keys change the campaign
    file (e.g. ``campaign.workers=1``); every other key changes the base case before the
    variant and grid overrides are applied (so a variant or grid value wins over --set).
    Raises UserError (exit 2) naming the file and key of every problem.
    """
    path = Path(path)
    overrides = list(overrides or [])
    src = str(path)
    raw = read_toml(path)
    text = path.read_text(encoding="utf-8")
    own, case_overrides = _split_overrides(overrides)
    if own:
        raw = apply_overrides(raw, own, src)
    try:
        spec = CampaignFile.model_validate(raw)
    except ValidationError as exc:
        raise format_validation_error(exc, src, CampaignFile) from None

    base_path = (path.parent / spec.campaign.base).resolve()
    if not base_path.is_file():
        raise UserError(f"{src}: campaign.base: expected an existing case file, "
                        f"got {spec.campaign.base!r} ({base_path} not found)")
    base_raw = read_toml(base_path)
    if case_overrides:
        base_raw = apply_overrides(base_raw, case_overrides, src)
    set_keys = [o.partition("=")[0].strip() for o in case_overrides]
    _validate(base_raw, str(base_path), set_keys)     # the base itself must be a valid case
    if spec.observations is not None:
        base_raw = copy.deepcopy(base_raw)
        base_raw["observations"] = spec.observations.model_dump()
        _validate(base_raw, src)                      # errors read "campaign.toml: observations.x"

    campaign = CampaignConfig(spec=spec, path=path, base_path=base_path, toml_text=text,
                              overrides=overrides)
    campaign.runs = expand_runs(spec, base_raw, src)
    return campaign


def expand_runs(spec: CampaignFile, base_raw: dict, source: str) -> list[RunSpec]:
    """Variants (outer, file order) x grid points (inner, Cartesian product in key order).

    Each run is the base case with the variant's overrides, then the grid point's, applied
    and validated. Overrides that break the case raise UserError lines
    ``FILE: variant 'NAME' / grid KEY=VALUE: <case error>``; a variant may not set a key the
    grid sweeps, and two runs may not give the same case (same hash).
    """
    errors: list[str] = []
    grid_keys = list(spec.grid)
    for variant in spec.variant:
        for key in variant.overrides:
            if key in spec.grid:
                errors.append(f"{source}: variant '{variant.name}': {key}: expected a key "
                              f"the grid does not sweep, got it in both [grid] and the variant")
    # each grid value on its own first: an error then names exactly one key and value
    for key, values in spec.grid.items():
        for value in values:
            ctx = f"{source}: grid {key}={value!r}"
            try:
                _validate(apply_overrides(copy.deepcopy(base_raw), {key: value}, ctx), ctx)
            except UserError as err:
                errors.extend(_rewrap(err, ctx))
    if errors:
        raise UserError(list(dict.fromkeys(errors)))

    variants = spec.variant or [None]
    points = list(itertools.product(*(spec.grid[k] for k in grid_keys)))
    runs: list[RunSpec] = []
    for variant in variants:
        vname = variant.name if variant is not None else ""
        vover = variant.overrides if variant is not None else {}
        for point in points:
            params = dict(zip(grid_keys, point))
            label = " x ".join(filter(None, [
                f"variant '{vname}'" if vname else "",
                ("grid " + ", ".join(f"{k}={v!r}" for k, v in params.items())) if params else "",
            ])) or "base case"
            ctx = f"{source}: {label}"
            try:
                raw = apply_overrides(copy.deepcopy(base_raw), vover, ctx) if vover else base_raw
                raw = apply_overrides(copy.deepcopy(raw), params, ctx) if params else raw
                case = _validate(copy.deepcopy(raw), ctx)
            except UserError as err:
                errors.extend(_rewrap(err, ctx))
                continue
            runs.append(RunSpec(index=len(runs), variant=vname, params=params, case=case,
                                sha256=case_sha256(case)))
    if errors:
        raise UserError(list(dict.fromkeys(errors)))

    seen: dict[str, RunSpec] = {}
    for run in runs:
        other = seen.setdefault(run.sha256, run)
        if other is not run:
            errors.append(f"{source}: {_describe(run)}: expected a case different from "
                          f"every other run, got the same case as {_describe(other)}")
    if errors:
        raise UserError(errors)
    return runs


def _describe(run: RunSpec) -> str:
    parts = ([f"variant '{run.variant}'"] if run.variant else []) + \
            [f"{k}={v!r}" for k, v in run.params.items()]
    return " ".join(parts) or "base"
