"""A throwaway PostgreSQL server on this machine, for the tests and measurements of a
search shared through PostgreSQL (test/test_search_pg.py, tools/search_rate.py).

Debian's `postgresql` package (tools/bootstrap installs it when it can): `initdb`
into a new temporary folder, `pg_ctl start` on a free localhost port (TCP on
127.0.0.1 only, its Unix socket inside that folder), a user with a password and
one database; `stop()` shuts it down (fast mode) and deletes the folder.
PostgreSQL refuses to run as root, so as root the server runs as the `postgres`
user (made by Debian's package), else as `nobody`. The binaries are looked up in
$SNGNN_PG_BINDIR, then /usr/lib/postgresql/<version>/bin (newest), then PATH.

    with ScratchServer() as pg:   # pg.url: postgresql+psycopg://sngnn:PW@127.0.0.1:PORT/search
        ...

    .venv/bin/python tools/pg_scratch.py -- COMMAND ARGS...
        runs COMMAND with $SNGNN_PG_URL set to a new server's URL, then stops it

Standard library only.
"""

from __future__ import annotations

import glob
import os
import pwd
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

USER = "sngnn"
DATABASE = "search"
INSTALL_HINT = ("Debian: apt-get install postgresql (tools/bootstrap does it when run as root "
                "with apt-get)")


class NoServer(RuntimeError):
    """PostgreSQL's server binaries are not installed here."""


def bindir() -> Path:
    """The folder with initdb, pg_ctl and createdb; NoServer if there is none."""
    wanted = ("initdb", "pg_ctl", "postgres", "createdb")
    found = []
    if os.environ.get("SNGNN_PG_BINDIR"):
        found.append(Path(os.environ["SNGNN_PG_BINDIR"]))
    found += sorted((Path(p) for p in glob.glob("/usr/lib/postgresql/*/bin")),
                    key=lambda p: int(re.sub(r"\D", "", p.parent.name) or 0), reverse=True)
    if shutil.which("initdb"):
        found.append(Path(shutil.which("initdb") or "").resolve().parent)
    for d in found:
        if all((d / name).is_file() for name in wanted):
            return d
    raise NoServer(f"no PostgreSQL server binaries (initdb, pg_ctl) found; {INSTALL_HINT}")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ScratchServer:
    """One PostgreSQL server in a temporary folder; `url` while it runs."""

    def __init__(self) -> None:
        self.bin = bindir()
        self.password = secrets.token_hex(12)
        self.root: Path | None = None
        self.port = 0
        self._as: dict[str, Any] = {}
        self._env: dict[str, str] = {}

    @property
    def url(self) -> str:
        """SQLAlchemy URL of the database, password included (the docs' form)."""
        return (f"postgresql+psycopg://{USER}:{self.password}@127.0.0.1:{self.port}/"
                f"{DATABASE}")

    @property
    def url_without_password(self) -> str:
        """The same URL without the password (libpq then reads it from PGPASSFILE)."""
        return f"postgresql+psycopg://{USER}@127.0.0.1:{self.port}/{DATABASE}"

    def passfile(self, path: Path) -> Path:
        """Write a libpq password file for this server to `path` (mode 0600)."""
        path.write_text(f"127.0.0.1:{self.port}:{DATABASE}:{USER}:{self.password}\n")
        path.chmod(0o600)
        return path

    def _server_cmd(self, *cmd: str | Path, check: bool = True) -> subprocess.CompletedProcess:
        """Run a server binary as the server's user (not root), output captured."""
        res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                             cwd=self.root, env=self._env, timeout=120, **self._as)
        if check and res.returncode != 0:
            raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({res.returncode}):\n"
                               f"{res.stdout}{res.stderr}{self.log_tail()}")
        return res

    def log_tail(self, lines: int = 30) -> str:
        log = self.root / "server.log" if self.root else None
        if not log or not log.is_file():
            return ""
        return "--- server.log ---\n" + "\n".join(log.read_text().splitlines()[-lines:])

    def start(self) -> ScratchServer:
        self.root = Path(tempfile.mkdtemp(prefix="sngnn-pg-"))
        self._env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LC_ALL": "C",
                     "HOME": str(self.root), "TZ": "UTC"}
        if os.geteuid() == 0:  # postgres will not run as root
            try:
                pw = pwd.getpwnam("postgres")
            except KeyError:
                pw = pwd.getpwnam("nobody")
            os.chown(self.root, pw.pw_uid, pw.pw_gid)
            self._as = {"user": pw.pw_uid, "group": pw.pw_gid, "extra_groups": []}
        try:
            pwfile = self.root / "pw"
            pwfile.write_text(self.password + "\n")
            if self._as:
                os.chown(pwfile, self._as["user"], self._as["group"])
            self._server_cmd(self.bin / "initdb", "-D", self.root / "data", "-U", USER,
                             f"--pwfile={pwfile}", "--auth=scram-sha-256", "--encoding=UTF8",
                             "--locale=C", "--no-sync")
            pwfile.unlink()
            for attempt in range(3):  # the port may be taken between free_port() and bind
                self.port = free_port()
                opts = (f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 "
                        "-c max_connections=50")
                res = self._server_cmd(self.bin / "pg_ctl", "-D", self.root / "data", "-l",
                                       self.root / "server.log", "-w", "-t", "60", "-o", opts,
                                       "start", check=attempt == 2)
                if res.returncode == 0:
                    break
            subprocess.run([str(self.bin / "createdb"), "-h", "127.0.0.1", "-p", str(self.port),
                            "-U", USER, DATABASE], check=True, capture_output=True, timeout=60,
                           env={**os.environ, "PGPASSWORD": self.password})
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Shut the server down (fast: running transactions are rolled back), delete its folder."""
        if self.root is None:
            return
        data = self.root / "data"
        if (data / "postmaster.pid").is_file():
            res = self._server_cmd(self.bin / "pg_ctl", "-D", data, "-m", "fast", "-w", "-t",
                                   "30", "stop", check=False)
            if res.returncode != 0 and (data / "postmaster.pid").is_file():
                try:  # it would not stop: end it (only the postmaster this object started)
                    os.kill(int((data / "postmaster.pid").read_text().split()[0]),
                            signal.SIGKILL)
                    time.sleep(1)
                except (OSError, ValueError, IndexError):
                    pass
        shutil.rmtree(self.root, ignore_errors=True)
        self.root = None

    def __enter__(self) -> ScratchServer:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()


def main(argv: list[str]) -> int:
    if argv[:1] == ["--"]:
        argv = argv[1:]
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        server = ScratchServer()
    except NoServer as exc:
        print(f"pg_scratch: {exc}", file=sys.stderr)
        return 2
    with server:
        print(f"pg_scratch: PostgreSQL on 127.0.0.1:{server.port} ({server.bin}); "
              "SNGNN_PG_URL is its URL", file=sys.stderr)
        try:
            return subprocess.call(argv, env={**os.environ, "SNGNN_PG_URL": server.url})
        except KeyboardInterrupt:
            return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
