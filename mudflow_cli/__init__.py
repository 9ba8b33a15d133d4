"""mudsph: parametric SPH campaigns for muddy debris flows (Pasculli et al.).

The Python API (docs/api.md; mudflow_cli/api.py): ``load_case``, ``run``, ``sweep``, ``score``,
``calibrate``, ``sensitivity``, ``open_dataset``; bad input raises ``InputError``. Importing the
package is cheap: Numba, xarray and the engine load when a function needs them.
"""

__version__ = "0.10.1"

from mudflow_cli.api import (  # noqa: E402 - after __version__, which the modules import
    InputError,
    calibrate,
    load_case,
    open_dataset,
    run,
    score,
    sensitivity,
    sweep,
)

__all__ = ["__version__", "InputError", "load_case", "run", "sweep", "score", "calibrate",
           "sensitivity", "open_dataset"]
