"""Data: loaders, mirroring, range-of-motion fitting, keypoint extraction, the demo generator.

The public API, by module (see ``docs/data.md``):

- :mod:`~trajbench.data.ue_adl`: ``load_ue_adl_file``, ``load_ue_adl`` (UE-ADL angle CSVs);
- :mod:`~trajbench.data.table`: ``load_table`` (generic CSV/XLSX joint-angle tables);
- :mod:`~trajbench.data.mot`: ``load_mot`` (OpenSim coordinates);
- :mod:`~trajbench.data.mirror`: ``mirror``, ``to_lab_frame``, ``to_anatomical``;
- :mod:`~trajbench.data.fit`: ``fit_to_limits``, ``FitReport``, ``ClampRecord``;
- :mod:`~trajbench.data.keypoints`: ``extract_keypoints``;
- :mod:`~trajbench.data.datasets`: ``load_dataset``, ``prepare_trial``, ``PreparedTrial``;
- :mod:`~trajbench.data.demo`: the generative model of the drinking task and the demo dataset.
"""

from typing import TYPE_CHECKING

from trajbench.data.mirror import mirror, to_anatomical, to_lab_frame
from trajbench.lazy import lazy_names

if TYPE_CHECKING:
    from trajbench.data.datasets import PreparedTrial, load_dataset, prepare_trial, register_prefix
    from trajbench.data.fit import ClampRecord, FitReport, fit_to_limits
    from trajbench.data.keypoints import DEFAULT_K, extract_keypoints
    from trajbench.data.mot import load_mot
    from trajbench.data.table import load_table
    from trajbench.data.ue_adl import load_ue_adl, load_ue_adl_file

__all__ = [
    "DEFAULT_K",
    "ClampRecord",
    "FitReport",
    "PreparedTrial",
    "extract_keypoints",
    "fit_to_limits",
    "load_dataset",
    "load_mot",
    "load_table",
    "load_ue_adl",
    "load_ue_adl_file",
    "mirror",
    "prepare_trial",
    "register_prefix",
    "to_anatomical",
    "to_lab_frame",
]

__getattr__ = lazy_names(
    __name__,
    {
        "PreparedTrial": "trajbench.data.datasets",
        "load_dataset": "trajbench.data.datasets",
        "prepare_trial": "trajbench.data.datasets",
        "register_prefix": "trajbench.data.datasets",
        "ClampRecord": "trajbench.data.fit",
        "FitReport": "trajbench.data.fit",
        "fit_to_limits": "trajbench.data.fit",
        "DEFAULT_K": "trajbench.data.keypoints",
        "extract_keypoints": "trajbench.data.keypoints",
        "load_mot": "trajbench.data.mot",
        "load_table": "trajbench.data.table",
        "load_ue_adl": "trajbench.data.ue_adl",
        "load_ue_adl_file": "trajbench.data.ue_adl",
    },
)
