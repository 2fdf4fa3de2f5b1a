"""Real disk faults during a run: a small tmpfs filled up or remounted read-only, the run dir
removed, made immutable, or its ``models/`` replaced by a file. Each ends the run with one line
naming the path and the cause, exit 1, status FAILED wherever run.json can still be written,
and the last good checkpoint untouched (the newest checkpoint folder always holds a complete one).

Mounting needs root (as in CI); elsewhere these tests are skipped.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

import pytest
import torch

from decomarl.training.checkpoint import FILE, checkpoint_steps

from conftest import read_run, sacred_run_dirs, start_main

SMALL_QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "batch_size=2",
              "test_nepisode=2", "use_tqdm=False", "use_tensorboard=False"]
LONG = ["t_max=1000000", "test_interval=200", "log_interval=200", "save_model_interval=200"]


@pytest.fixture
def tmpfs(tmp_path):
    """A 16 MB tmpfs at ``tmp_path/disk`` (unmounted after the test)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("mounting a tmpfs needs root")
    yield mnt
    subprocess.run(["chattr", "-R", "-i", str(mnt)], capture_output=True)
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _start_and_wait_for_checkpoints(res, cwd, n: int = 1, extra: tuple[str, ...] = ()):
    """A long QMIX run under ``res``; returns (process, run dir) once it has ``n`` checkpoints."""
    proc = start_main([*SMALL_QMIX, *LONG, *extra, f"local_results_path={res}"], cwd=str(cwd))
    t0 = time.time()
    while True:
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        assert time.time() - t0 < 240, "timed out"
        runs = sacred_run_dirs(str(res))
        if runs and os.path.isdir(os.path.join(runs[0], "models")) and \
                len(checkpoint_steps(os.path.join(runs[0], "models"))) >= n:
            return proc, runs[0]
        time.sleep(0.05)


def _finish(proc) -> tuple[int, list[str]]:
    _, stderr = proc.communicate(timeout=180)
    return proc.returncode, stderr.strip().splitlines()


def _assert_checkpoints_whole(run: str) -> None:
    """Every checkpoint folder holds a complete, loadable checkpoint and no .tmp."""
    models = os.path.join(run, "models")
    folders = sorted(os.listdir(models), key=int)
    assert folders and checkpoint_steps(models) == [int(f) for f in folders], folders
    for f in folders:
        assert os.listdir(os.path.join(models, f)) == [FILE]
        torch.load(os.path.join(models, f, FILE), weights_only=True)


def _fill(mnt, leave: int) -> None:
    """Fill the file system at ``mnt`` up to ``leave`` bytes free (0: until it refuses a byte)."""
    try:
        with open(os.path.join(mnt, "filler"), "wb") as f:
            free = os.statvfs(mnt).f_bavail * os.statvfs(mnt).f_frsize
            f.write(b"\0" * max(0, free - leave))
            while not leave:
                f.write(b"\0" * 4096)
                f.flush()
    except OSError as e:
        assert e.errno == 28 and not leave, e  # ENOSPC: full


def _remount_read_only(mnt) -> None:
    """``mount -o remount,ro`` (retried: it is refused while a checkpoint is open for writing)."""
    for _ in range(200):
        if subprocess.run(["mount", "-o", "remount,ro", str(mnt)], capture_output=True).returncode == 0:
            return
        time.sleep(0.02)
    raise AssertionError(f"could not remount {mnt} read-only")


def _one_line_end(lines: list[str], needle: str) -> str:
    """The run's last line, a one-line error holding ``needle``; no traceback anywhere."""
    assert lines[-1].startswith("decomarl: error: ") and needle in lines[-1], lines[-20:]
    assert not any("Traceback" in ln or "Exception in thread" in ln for ln in lines), lines
    return lines[-1]


def test_full_disk_fails_the_run_in_one_line_and_keeps_the_checkpoints(tmpfs):
    res = tmpfs / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmpfs.parent)
    _fill(tmpfs, leave=96 * 1024)  # run.json and metrics fit, a checkpoint (~600 KB) does not
    rc, lines = _finish(proc)
    assert rc == 1, lines[-20:]
    assert lines[-1].startswith("decomarl: error: cannot write ") and "No space left on device (ENOSPC)" in lines[-1]
    assert str(res) in lines[-1] and "last checkpoint" in lines[-1], lines[-1]
    assert not any("Traceback" in ln for ln in lines), lines
    assert read_run(run)["status"] == "FAILED"
    _assert_checkpoints_whole(run)


def test_read_only_remount_fails_the_run_in_one_line(tmpfs):
    res = tmpfs / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmpfs.parent)
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    rc, lines = _finish(proc)
    assert rc == 1, lines[-20:]
    assert lines[-1].startswith("decomarl: error: cannot write ") and "Read-only file system (EROFS)" in lines[-1]
    assert lines[-1].endswith("; run.json not updated: Read-only file system (EROFS)"), lines[-1]
    assert not any("Traceback" in ln for ln in lines), lines
    assert read_run(run)["status"] == "RUNNING"  # the disk took no write at all: said so in the line
    _assert_checkpoints_whole(run)


def test_removed_run_dir_fails_the_run_and_is_not_made_again(tmp_path):
    res = tmp_path / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmp_path)
    os.rename(run, run + ".removed")  # at once (a live run writes into it while rmtree walks it)
    shutil.rmtree(run + ".removed")
    rc, lines = _finish(proc)
    assert rc == 1, lines[-20:]
    assert lines[-1].startswith(f"decomarl: error: cannot write {run}") and "(ENOENT)" in lines[-1], lines[-1]
    assert lines[-1].endswith(f"run stopped, the run dir {run} is gone; run.json not updated: No such file or "
                              f"directory (ENOENT)"), lines[-1]
    assert not any("Traceback" in ln for ln in lines), lines
    assert not os.path.exists(run)  # nothing written into a new copy of it


def test_models_replaced_by_a_file_fails_the_run(tmp_path):
    res = tmp_path / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmp_path)
    models = os.path.join(run, "models")
    os.rename(models, models + ".old")
    open(models, "w").close()
    rc, lines = _finish(proc)
    assert rc == 1, lines[-20:]
    assert lines[-1] == f"decomarl: error: cannot write {models}: Not a directory (ENOTDIR); run stopped, " \
                        f"no complete checkpoint in the run dir", lines[-1]
    assert read_run(run)["status"] == "FAILED"


def test_immutable_models_folder_fails_the_run(tmpfs):
    res = tmpfs / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmpfs.parent)
    models = os.path.join(run, "models")
    subprocess.run(["chattr", "+i", models], check=True)
    rc, lines = _finish(proc)
    subprocess.run(["chattr", "-i", models], check=True)
    assert rc == 1, lines[-20:]
    assert lines[-1].startswith(f"decomarl: error: cannot write {models}/") and "(EPERM)" in lines[-1], lines[-1]
    assert read_run(run)["status"] == "FAILED"
    _assert_checkpoints_whole(run)


def test_tensorboard_writer_thread_disk_full_fails_the_run_in_one_line(tmp_path):
    """The event file's writes go through TensorBoard's own thread: a 64 KB tmpfs mounted over the
    run's tb/ and filled makes them (and only them) fail with ENOSPC."""
    res = tmp_path / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmp_path, extra=("use_tensorboard=True",))
    tb = os.path.join(run, "tb")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", tb], capture_output=True).returncode:
        proc.kill()
        pytest.skip("mounting a tmpfs needs root")
    try:
        _fill(tb, leave=0)
        rc, lines = _finish(proc)
    finally:
        subprocess.run(["umount", "-l", tb], capture_output=True)
    assert rc == 1, lines[-20:]
    line = _one_line_end(lines, "No space left on device (ENOSPC); run stopped, last checkpoint")
    assert line.startswith(f"decomarl: error: cannot write {tb}/events.out.tfevents."), line
    assert read_run(run)["status"] == "FAILED"
    _assert_checkpoints_whole(run)


def test_zero_bytes_free_mid_run_marks_the_run_failed(tmpfs):
    """Not one byte left: the run dir's reserve, removed before the final status, gives run.json room."""
    res = tmpfs / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmpfs.parent)
    _fill(tmpfs, leave=0)
    rc, lines = _finish(proc)
    assert rc == 1, lines[-20:]
    line = _one_line_end(lines, "No space left on device (ENOSPC); run stopped, last checkpoint")
    assert "not updated" not in line and "?" not in line.split(";")[0], line
    assert read_run(run)["status"] == "FAILED"
    assert not os.path.exists(os.path.join(run, ".reserve"))
    _assert_checkpoints_whole(run)


def test_zero_bytes_free_at_the_start_is_refused_before_a_run_dir(tmpfs):
    _fill(tmpfs, leave=0)
    res = tmpfs / "res"
    rc, lines = _finish(start_main([*SMALL_QMIX, f"local_results_path={res}"], cwd=str(tmpfs.parent)))
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0] == f"decomarl: error: local_results_path={res}: cannot write in {tmpfs} (No space left on " \
                       f"device)", lines
    assert not os.path.exists(res)


@pytest.mark.parametrize("fault", ["full", "read_only"])
def test_sigterm_when_run_json_cannot_be_written(fault, tmpfs):
    """SIGTERM asks for a checkpoint on a disk that takes none: one line, a non-zero exit, the
    earlier checkpoints whole; run.json marked where the disk allows, else the line says so."""
    res = tmpfs / "res"
    proc, run = _start_and_wait_for_checkpoints(res, tmpfs.parent)
    models = os.path.join(run, "models")
    before = {f: os.path.getmtime(os.path.join(models, f, FILE)) for f in os.listdir(models)}
    if fault == "full":
        _fill(tmpfs, leave=0)
    else:
        _remount_read_only(tmpfs)
    proc.send_signal(signal.SIGTERM)
    rc, lines = _finish(proc)
    assert rc == 1, lines[-20:]
    if fault == "full":
        _one_line_end(lines, "No space left on device (ENOSPC); run stopped, last checkpoint")
        assert read_run(run)["status"] == "FAILED"
    else:
        line = _one_line_end(lines, "Read-only file system (EROFS); run stopped, last checkpoint")
        assert line.endswith("; run.json not updated: Read-only file system (EROFS)"), line
    assert {f: os.path.getmtime(os.path.join(models, f, FILE)) for f in before} == before
    _assert_checkpoints_whole(run)


# --------------------------------------------------------------- results paths refused up front
@pytest.mark.parametrize("kind, needle", [("too_long_name", "too long: the name"), ("too_long_path", "too long: the path"),
                                          ("dangling_symlink", "is a dangling symlink (to "),
                                          ("empty", "local_results_path: empty"), ("empty_quoted", "empty")])
def test_bad_results_path_is_one_line_before_anything_is_written(kind, needle, tmp_path, capsys, monkeypatch):
    from decomarl.main import main
    work = tmp_path / "cwd"
    work.mkdir()
    link = tmp_path / "link"
    os.symlink(tmp_path / "nowhere", link)
    value = {"too_long_name": str(tmp_path / ("x" * 300)), "too_long_path": str(tmp_path / "/".join(["y" * 200] * 20)),
             "dangling_symlink": str(link / "res"), "empty": "", "empty_quoted": "''"}[kind]
    monkeypatch.chdir(work)
    rc = main(["main.py", *SMALL_QMIX, f"local_results_path={value}"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("decomarl: error: local_results_path") \
        and needle in lines[0], lines
    assert os.listdir(work) == [] and sorted(os.listdir(tmp_path)) == ["cwd", "link"]
