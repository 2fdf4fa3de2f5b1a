"""``--shard K/N`` (conftest.py): the shards split the selected tests by whole files, together
hold each test once, and a bad spec is a usage error."""
from __future__ import annotations

import subprocess
import sys

from conftest import ROOT

FILES = ["tests/test_live_steps.py", "tests/test_package_layout.py", "tests/test_flat_params.py"]


def _collect(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-p", "no:cacheprovider", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def _ids(out: str) -> list[str]:
    return [line for line in out.splitlines() if "::" in line]


def test_shards_split_by_whole_files_and_hold_every_test_once():
    everything = _ids(_collect(*FILES).stdout)
    shards = [_ids(_collect(*FILES, f"--shard={k}/2").stdout) for k in (1, 2)]
    assert len(everything) > 10 and all(shards), shards
    assert sorted(shards[0] + shards[1]) == sorted(everything)
    files = [{i.split("::")[0] for i in s} for s in shards]
    assert not files[0] & files[1], files


def test_a_bad_shard_is_a_usage_error():
    r = _collect(FILES[0], "--shard=3/2")
    assert r.returncode == 4, r.stdout + r.stderr
    assert "--shard '3/2': expected K/N with 1 <= K <= N" in r.stderr
