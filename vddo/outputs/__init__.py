"""Output folders and files that never touch what the user made: run folders with a manifest
(:mod:`vddo.outputs.manifest`) and single files, strict JSON (:mod:`vddo.outputs.files`)."""

from vddo.outputs.files import (
    GENERATOR,
    StagedFile,
    check_output_file,
    dumps,
    stage_json,
    strict,
    write_json,
    write_text_atomic,
)
from vddo.outputs.manifest import (
    MARKER,
    RunDir,
    check_files_dir,
    check_name,
    check_run_dir,
    files_under,
    foreign_files,
    is_vddo_dir,
    prepare_files_dir,
    read_manifest,
    record,
    remove_made,
    remove_run_dir,
)

__all__ = [
    "GENERATOR",
    "MARKER",
    "RunDir",
    "StagedFile",
    "check_files_dir",
    "check_name",
    "check_output_file",
    "check_run_dir",
    "dumps",
    "files_under",
    "foreign_files",
    "is_vddo_dir",
    "prepare_files_dir",
    "read_manifest",
    "record",
    "remove_made",
    "remove_run_dir",
    "stage_json",
    "strict",
    "write_json",
    "write_text_atomic",
]
