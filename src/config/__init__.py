"""Config: the YAML layers (``default.yaml``, ``envs/``, ``algs/``, ``profiles/``) and what reads
them — the loader (layering, ``extends:``), the schema (every key's type and range), the frozen
view a run reads, the checks on a merged config and the config of a resumed run."""
