"""A private PostgreSQL server for a test: initdb + pg_ctl on a temporary folder and free port.

Finds Debian's binaries (/usr/lib/postgresql/<version>/bin) or any initdb on
PATH; runs them as the ``postgres`` user when the test runs as root (initdb
refuses root). ``None`` from :func:`find_binaries` means: skip, naming why.
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from survey_helpers import free_port


def find_binaries() -> Path | None:
    """The folder holding initdb, pg_ctl and createdb (newest Debian version first)."""
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)
    found = shutil.which("initdb")
    if found:
        candidates.append(str(Path(os.path.realpath(found)).parent))
        candidates.append(str(Path(found).parent))
    for folder in candidates:
        if all((Path(folder) / b).exists() for b in ("initdb", "pg_ctl", "createdb")):
            return Path(folder)
    return None


@dataclass
class Server:
    bin: Path
    base: Path
    port: int
    user: str = "lake"

    def _run(self, *command: str) -> None:
        text = " ".join(f"'{c}'" for c in command)
        if os.geteuid() == 0:
            args = ["su", "postgres", "-s", "/bin/sh", "-c", text]
        else:
            args = ["/bin/sh", "-c", text]
        env = os.environ | {"LC_ALL": "C", "LANG": "C"}
        out = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
        if out.returncode:
            raise RuntimeError(f"{command[0]} failed: {out.stdout[-1000:]}{out.stderr[-1000:]}")

    def start(self) -> Server:
        self.base.mkdir(parents=True, exist_ok=True)
        if os.geteuid() == 0:
            shutil.chown(self.base, "postgres")
        data = self.base / "data"
        self._run(str(self.bin / "initdb"), "-D", str(data), "-A", "trust", "-U", self.user,
                  "--locale=C", "-E", "UTF8")  # fmt: skip
        options = f"-p {self.port} -k {self.base} -c listen_addresses= -c lc_messages=C"
        self._run(str(self.bin / "pg_ctl"), "-D", str(data), "-o", options,
                  "-l", str(self.base / "log"), "-w", "start")  # fmt: skip
        deadline = time.monotonic() + 30
        while True:
            try:
                self._run(str(self.bin / "createdb"), "-h", str(self.base), "-p", str(self.port),
                          "-U", self.user, "lake")  # fmt: skip
                return self
            except RuntimeError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)

    def stop(self) -> None:
        self._run(
            str(self.bin / "pg_ctl"), "-D", str(self.base / "data"), "-m", "immediate", "stop"
        )

    @property
    def url(self) -> str:
        return f"postgresql://{self.user}@/lake?host={self.base}&port={self.port}"


def start_server(base: Path) -> Server:
    folder = find_binaries()
    assert folder is not None
    return Server(folder, base, free_port()).start()
