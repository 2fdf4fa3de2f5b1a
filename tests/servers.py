"""Real servers for the backend tests, started by the tests themselves and stopped at the end.

* ``slurm_cluster``: a one-node Slurm cluster on loopback: munged on a private socket and key,
  slurmctld and slurmd (as root) with a private slurm.conf, state and spool dirs and free ports.
  Requeued jobs wait ``cred_expire`` (5 s) instead of Slurm's 120 s before they start again.
* ``ray_cluster``: a two-node Ray cluster on 127.0.0.2 (head) and 127.0.0.3, one CPU each, with a
  private ``RAY_TMPDIR`` and auth token file.

Each fixture skips, saying why, only where the programs are missing (``.ci/install_servers.sh``
installs Slurm and munge). Every process is stopped by its own id or process group, never by
name, so servers other people run on this machine are left alone. A test module gets them with
``pytest_plugins = ["servers"]``.
"""
from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import pytest

SLURM_PROGRAMS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "scancel", "srun", "sinfo")


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _tail(path: str, n: int = 3000) -> str:
    try:
        with open(path) as f:
            return f.read()[-n:]
    except OSError:
        return ""


def _wait(predicate, timeout: float, what: str, log: str | None = None) -> None:
    t0 = time.time()
    while not predicate():
        if time.time() - t0 > timeout:
            raise RuntimeError(f"{what} not up after {timeout:.0f} s\n{_tail(log) if log else ''}")
        time.sleep(0.2)


def _stop_group(proc: subprocess.Popen, timeout: float = 15.0) -> None:
    """SIGTERM to the process group ``proc`` leads (started with ``setsid``), then SIGKILL what is left."""
    try:
        pgid = os.getpgid(proc.pid)
    except ProcessLookupError:
        return
    for sig, wait_s in ((signal.SIGTERM, timeout), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        t0 = time.time()
        while time.time() - t0 < wait_s:
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                proc.poll()
                return
            proc.poll()
            time.sleep(0.2)


def _stop_pid(pid: int, timeout: float = 10.0) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            return
        t0 = time.time()
        while time.time() - t0 < timeout:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.2)


# ----------------------------------------------------------------------------------------- Slurm
@dataclass
class SlurmCluster:
    conf: str
    dir: str
    partition: str = "debug"
    env: dict[str, str] = field(default_factory=dict)  # SLURM_CONF, for the sweep's subprocesses

    def run(self, *args: str) -> str:
        """A Slurm client command against this cluster; its stdout."""
        return subprocess.run(list(args), env={**os.environ, **self.env}, capture_output=True, text=True,
                              check=True, timeout=60).stdout


SLURM_CONF = """\
ClusterName=decomarl{port}
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={d_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={dir}/munge/munge.socket,cred_expire=5
StateSaveLocation={dir}/state
SlurmdSpoolDir={dir}/spool
SlurmctldPidFile={dir}/slurmctld.pid
SlurmdPidFile={dir}/slurmd.pid
SlurmctldLogFile={dir}/log/slurmctld.log
SlurmdLogFile={dir}/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SchedulerParameters=bf_interval=1,sched_interval=1,sched_min_interval=0
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
ReturnToService=2
KillWait=10
MinJobAge=600
NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=48:00:00 State=UP
"""


def _start_munged(d: str) -> int:
    """munged on a private key and socket; -> its pid."""
    m = os.path.join(d, "munge")
    os.makedirs(m, mode=0o700)
    key = os.path.join(m, "munge.key")
    with open(key, "wb") as f:
        f.write(os.urandom(128))
    os.chmod(key, 0o600)
    subprocess.run(["munged", "--force", f"--socket={m}/munge.socket", f"--key-file={key}",
                    f"--log-file={m}/munged.log", f"--pid-file={m}/munged.pid", f"--seed-file={m}/munged.seed"],
                   check=True, capture_output=True, timeout=30)
    _wait(lambda: os.path.exists(f"{m}/munged.pid") and os.path.exists(f"{m}/munge.socket"), 15, "munged")
    return int(_tail(f"{m}/munged.pid").strip())


@pytest.fixture(scope="session")
def slurm_cluster() -> Iterator[SlurmCluster]:
    missing = [p for p in SLURM_PROGRAMS if shutil.which(p) is None]
    if missing:
        pytest.skip(f"Slurm is not installed here (no {missing[0]} on PATH; .ci/install_servers.sh installs it)")
    if os.geteuid() != 0:
        pytest.skip("slurmd must run as root (it starts jobs as their users)")
    d = tempfile.mkdtemp(prefix="decomarl-slurm-")  # short: the munge socket path must fit in 108 bytes
    for sub in ("state", "spool", "log"):
        os.makedirs(os.path.join(d, sub))
    host = socket.gethostname()
    ctld_port, d_port = free_port(), free_port()
    conf = os.path.join(d, "slurm.conf")
    with open(conf, "w") as f:
        f.write(SLURM_CONF.format(host=host, port=ctld_port, ctld_port=ctld_port, d_port=d_port, dir=d,
                                  cpus=max(2, os.cpu_count() or 2)))
    env = {"SLURM_CONF": conf}
    full_env = {**os.environ, **env}
    munged = _start_munged(d)
    daemons: list[subprocess.Popen] = []
    cluster = SlurmCluster(conf, d, env=env)
    try:
        for cmd in (["slurmctld", "-D", "-f", conf], ["slurmd", "-D", "-f", conf, "-N", host]):
            with open(os.path.join(d, "log", cmd[0] + ".out"), "w") as out:
                daemons.append(subprocess.Popen(cmd, env=full_env, stdout=out, stderr=subprocess.STDOUT,
                                                start_new_session=True))

        def idle() -> bool:
            for p in daemons:
                if p.poll() is not None:
                    raise RuntimeError(f"{p.args[0]} exited with {p.returncode}: "
                                       + _tail(os.path.join(d, "log", p.args[0] + ".log")))
            r = subprocess.run(["sinfo", "--noheader", "--format=%T"], env=full_env, capture_output=True, text=True,
                               check=False)
            return r.returncode == 0 and r.stdout.strip() == "idle"

        _wait(idle, 60, "the Slurm node", os.path.join(d, "log", "slurmctld.log"))
        yield cluster
    finally:
        subprocess.run(["scancel", "--user=root"], env=full_env, capture_output=True, timeout=60, check=False)
        t0 = time.time()
        while time.time() - t0 < 30:
            r = subprocess.run(["squeue", "--noheader"], env=full_env, capture_output=True, text=True, check=False)
            if r.returncode != 0 or not r.stdout.strip():
                break
            time.sleep(0.5)
        for p in reversed(daemons):
            _stop_group(p)
        _stop_pid(munged)
        shutil.rmtree(d, ignore_errors=True)


# ------------------------------------------------------------------------------------------- Ray
@dataclass
class RayCluster:
    address: str
    nodes: tuple[str, ...]
    env: dict[str, str] = field(default_factory=dict)  # RAY_TMPDIR, RAY_AUTH_TOKEN_PATH for drivers


def _ray_program() -> str | None:
    beside = os.path.join(os.path.dirname(sys.executable), "ray")
    return beside if os.path.exists(beside) else shutil.which("ray")


@pytest.fixture(scope="session")
def ray_cluster() -> Iterator[RayCluster]:
    ray = _ray_program()
    if ray is None:
        pytest.skip("Ray is not installed here (no ray program beside python or on PATH)")
    d = tempfile.mkdtemp(prefix="dray-")  # short: Ray's socket paths live under it
    token = os.path.join(d, "auth_token")
    with open(token, "w") as f:
        f.write(secrets.token_hex(32))
    os.chmod(token, 0o600)
    env = {"RAY_TMPDIR": d, "RAY_AUTH_TOKEN_PATH": token}
    full_env = {**os.environ, **env}
    head, worker = "127.0.0.2", "127.0.0.3"
    port = free_port(head)
    address = f"{head}:{port}"
    common = ["--num-cpus=1", "--disable-usage-stats", f"--temp-dir={d}", "--block"]
    starts = [
        ["--head", f"--node-ip-address={head}", f"--port={port}", "--include-dashboard=false",
         f"--dashboard-port={free_port()}", f"--ray-client-server-port={free_port(head)}",
         f"--dashboard-agent-listen-port={free_port(head)}"],
        [f"--address={address}", f"--node-ip-address={worker}", f"--dashboard-agent-listen-port={free_port(worker)}"],
    ]
    nodes: list[subprocess.Popen] = []
    try:
        for i, args in enumerate(starts):
            log = os.path.join(d, f"node{i}.log")
            with open(log, "w") as out:
                nodes.append(subprocess.Popen([ray, "start", *args, *common], env=full_env, stdout=out,
                                              stderr=subprocess.STDOUT, start_new_session=True))

            def started(p=nodes[-1], log=log) -> bool:
                if p.poll() is not None:
                    raise RuntimeError(f"ray start exited with {p.returncode}:\n{_tail(log)}")
                return "Ray runtime started" in _tail(log, 10**6)

            _wait(started, 120, f"Ray node {i}", log)
        yield RayCluster(address, (head, worker), env)
    finally:
        for p in reversed(nodes):
            _stop_group(p, timeout=3.0)  # some of Ray's processes take SIGTERM slowly: SIGKILL them then
        shutil.rmtree(d, ignore_errors=True)
