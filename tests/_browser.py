"""The headless-browser check of a page (the shared tool browser-check: Chromium with WebGL), for the
viewer tests; skips, saying why, without node or the tool."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import SHARED_DATA

BROWSER_CHECK = SHARED_DATA.parent / "tools" / "browser-check"


def browser_check(page: Path, shot: Path, wait_ms: int = 2500) -> dict:
    """browser-check's JSON report on ``page`` (page and console errors, outside requests, drawn
    fraction of the screenshot written to ``shot``)."""
    if shutil.which("node") is None:
        pytest.skip("needs node (>= 18) for the headless-browser check of the viewer page")
    if not BROWSER_CHECK.is_file():
        pytest.skip(f"needs the shared browser-check tool: {BROWSER_CHECK} is absent")
    done = subprocess.run([str(BROWSER_CHECK), str(page), str(shot), "--wait", str(wait_ms)], capture_output=True, text=True,
                          timeout=600)
    if done.returncode == 3:
        pytest.skip(f"browser-check could not install Chromium: {done.stderr.strip()}")
    return json.loads(done.stdout)
