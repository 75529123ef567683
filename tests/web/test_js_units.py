"""The browser client's pure JavaScript (input mapping, pose math, protocol, HUD) under node's test runner.

The ``*.test.mjs`` files beside this one import ``web_static/js`` as the browser does; this test runs
them so the README's one test command covers them. Needs Node.js 20 (``node`` on the PATH): in CI a
missing node fails, elsewhere it skips.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).parent


def test_javascript_units_pass_under_node():
    node = shutil.which("node")
    if node is None:
        if os.environ.get("CI"):
            pytest.fail(
                "node is not on the PATH; the CI machine must provide Node.js 20 for tests/web/*.test.mjs"
            )
        pytest.skip("node is not installed: the JavaScript unit tests need Node.js 20")
    files = sorted(HERE.glob("*.test.mjs"))
    assert files, f"no *.test.mjs files in {HERE}"
    result = subprocess.run(
        [node, "--test", "--test-reporter=tap", *map(str, files)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=HERE,
    )
    failed = [line for line in result.stdout.splitlines() if line.startswith("not ok")]
    assert result.returncode == 0, (
        f"node --test failed: {failed}\n{result.stdout[-4000:]}\n{result.stderr[-2000:]}"
    )
    assert "# fail 0" in result.stdout and "# pass 0" not in result.stdout, result.stdout[-1000:]
