"""A private PostgreSQL 15 cluster on loopback for the tests.

``with PostgresCluster() as url:`` runs ``initdb`` and ``pg_ctl`` from the postgresql-15 package
(as the ``postgres`` user when the tests run as root: PostgreSQL refuses to run as root) with the
data dir in a fresh temporary dir owned by that user, listening on 127.0.0.1 at a free port and on
a unix socket in that dir only; the cluster is stopped and its dir removed at the end. The cluster
trusts local connections and runs with ``fsync=off`` (test data only).
"""
from __future__ import annotations

import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from typing import Any

BIN = "/usr/lib/postgresql/15/bin"
TOOLS = ("initdb", "pg_ctl", "postgres")
START_TRIES = 3  # a free port may be taken between choosing it and the server binding it


def missing_reason() -> str | None:
    """Why no cluster can be started here (the binaries are missing), or None."""
    for tool in TOOLS:
        if not os.access(os.path.join(BIN, tool), os.X_OK):
            return f"PostgreSQL 15 not installed: no {BIN}/{tool} (apt-get install postgresql-15)"
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "PostgreSQL 15 not usable as root: no 'postgres' user to run it as"
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PostgresCluster:
    """A throw-away cluster; ``url`` is ``postgresql://postgres@127.0.0.1:<port>/postgres``."""

    def __init__(self) -> None:
        self.dir = tempfile.mkdtemp(prefix="decomarl-pg-")
        self.data = os.path.join(self.dir, "data")
        self.log = os.path.join(self.dir, "server.log")
        self.port = 0
        self.user: dict[str, Any] = {}
        if os.geteuid() == 0:
            pg = pwd.getpwnam("postgres")
            os.chown(self.dir, pg.pw_uid, pg.pw_gid)
            self.user = {"user": pg.pw_uid, "group": pg.pw_gid, "extra_groups": []}

    @property
    def url(self) -> str:
        return f"postgresql://postgres@127.0.0.1:{self.port}/postgres"

    def _run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run([os.path.join(BIN, args[0]), *args[1:]], cwd=self.dir, capture_output=True, text=True,
                              timeout=120, check=False, env={"PATH": "/usr/bin:/bin", "LC_ALL": "C"}, **self.user)

    def start(self) -> str:
        init = self._run("initdb", "-D", self.data, "-A", "trust", "-U", "postgres", "--no-sync", "-E", "UTF8")
        if init.returncode:
            raise RuntimeError(f"initdb failed: {init.stderr[-2000:]}")
        for _ in range(START_TRIES):
            self.port = free_port()
            opts = (f"-c listen_addresses=127.0.0.1 -c port={self.port} -c unix_socket_directories={self.dir} "
                    "-c fsync=off -c synchronous_commit=off -c full_page_writes=off")
            started = self._run("pg_ctl", "-D", self.data, "-l", self.log, "-o", opts, "-w", "-t", "60", "start")
            if started.returncode == 0:
                return self.url
        with open(self.log) as f:
            raise RuntimeError(f"pg_ctl start failed: {started.stderr[-1000:]} {f.read()[-2000:]}")

    def stop(self) -> None:
        if os.path.exists(os.path.join(self.data, "postmaster.pid")):
            self._run("pg_ctl", "-D", self.data, "-m", "immediate", "-w", "stop")  # test data: no checkpoint
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> str:
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc: Any) -> None:
        self.stop()
