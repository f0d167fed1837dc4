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
    process = subprocess.Popen([*KFSEM, "serve", "--store", str(store), "--port", "0", *args],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    found: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            match = re.search(r"listening on (http://\S+)", line)
            if match and not found:
                found.append(match.group(1))
                ready.set()
        ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        ready.wait(timeout)
        if not found:
            process.kill()
            _, errors = process.communicate(timeout=10)
            raise RuntimeError(f"kfsem serve did not start: {errors}")
        yield found[0]
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
