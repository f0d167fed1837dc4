"""Running ``kfsem serve`` for a test: a real server on a free loopback port."""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

KFSEM = [sys.executable, "-m", "kfsem_csp.cli"]


@contextlib.contextmanager
def running_server(store: str | Path, *args: str, timeout: float = 120.0) -> Iterator[str]:
    """``kfsem serve --store STORE --port 0 ARGS`` started, yielding its base URL
    (``http://127.0.0.1:PORT``) once it listens; stopped (and its workers with it) after."""
    # KFSEM_TOKEN left out: a developer's own token would make every test here a 401.
    environment = {k: v for k, v in os.environ.items() if k != "KFSEM_TOKEN"}
    process = subprocess.Popen([*KFSEM, "serve", "--store", str(store), "--port", "0", *args],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**environment, "PYTHONUNBUFFERED": "1"})
    found: list[str] = []
    errors: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            match = re.search(r"listening on (http://\S+)", line)
            if match and not found:
                found.append(match.group(1))
                ready.set()
        ready.set()

    def drain() -> None:  # read standard error all along, so that it never fills up
        assert process.stderr is not None
        errors.extend(process.stderr)

    readers = [threading.Thread(target=read, daemon=True), threading.Thread(target=drain, daemon=True)]
    for reader in readers:
        reader.start()
    try:
        ready.wait(timeout)
        if not found:
            process.kill()
            process.wait(timeout=10)
            readers[1].join(timeout=10)
            raise RuntimeError(f"kfsem serve did not start: {''.join(errors)}")
        yield found[0]
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        for reader in readers:
            reader.join(timeout=10)
        for stream in (process.stdout, process.stderr):
            if stream is not None:
                stream.close()
