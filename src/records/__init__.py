"""What a run leaves behind: the console / Sacred / TensorBoard logger, the run-record observers
(file, SQL, MongoDB, W&B), crash-safe run files, the run-dir lock and the readers the tools use."""
