"""Trained-model files: the zip a REQIBA model is saved in and its safe loader (:mod:`~reqiba_sb3.model_files.archive`),
the settings it records (:mod:`~reqiba_sb3.model_files.settings`), the scenario it was trained on
(:mod:`~reqiba_sb3.model_files.scenario`) and the size check made before anything is built
(:mod:`~reqiba_sb3.model_files.size`).
"""

from reqiba_sb3.model_files.archive import (
    EMBEDDED_FIELDS,
    FORMAT,
    FORMAT_VERSION,
    INFO_ENTRY,
    MAX_EMBEDDED_BYTES,
    MAX_EMBEDDED_FILES,
    MAX_INFO_BYTES,
    MAX_MEMBERS,
    MAX_TENSORS_BYTES,
    TENSORS_ENTRY,
    WEIGHTS_ENTRY_DIR,
    EmbeddedFile,
    ModelFileError,
    ModelFileInfo,
    load_model,
    load_model_file,
    read_model_info,
    save_model,
)
from reqiba_sb3.model_files.scenario import (
    attach_scenario,
    model_scenario,
    scenario_differences,
    shipped_weights_digest,
)

__all__ = [
    "EMBEDDED_FIELDS",
    "FORMAT",
    "FORMAT_VERSION",
    "INFO_ENTRY",
    "MAX_EMBEDDED_BYTES",
    "MAX_EMBEDDED_FILES",
    "MAX_INFO_BYTES",
    "MAX_MEMBERS",
    "MAX_TENSORS_BYTES",
    "TENSORS_ENTRY",
    "WEIGHTS_ENTRY_DIR",
    "EmbeddedFile",
    "ModelFileError",
    "ModelFileInfo",
    "attach_scenario",
    "load_model",
    "load_model_file",
    "model_scenario",
    "read_model_info",
    "save_model",
    "scenario_differences",
    "shipped_weights_digest",
]
