"""tests/benchmarks/gpu_check.sh without a GPU: it refuses to run, and with `--device cpu` every other step
(the clean install, the ATE comparisons, frame rates, the long demo against the hash-map estimate and grown
from a small hash map, the onnxruntime report) runs on tiny inputs and passes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO, shared_data

SCRIPT = REPO / "tests" / "benchmarks" / "gpu_check.sh"


def _run(*args: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, timeout=900,
                          env={**os.environ, "BARNLAB_PYTHON": sys.executable, **env})


def test_refuses_to_run_without_cuda():
    done = _run(CUDA_VISIBLE_DEVICES="")
    assert done.returncode == 2
    assert done.stdout.startswith("FAIL cuda: no CUDA device that Open3D can use")
    assert "install" not in done.stdout  # nothing else was tried


def test_every_step_but_cuda_passes_on_the_cpu_with_tiny_inputs():
    data = shared_data("tum_fr1_rpy_0_119")
    done = _run("--device", "cpu", "--data", str(data), "--frames", "4", "--long-frames", "8")
    lines = done.stdout.splitlines()
    assert done.returncode == 0, done.stdout + done.stderr
    assert all(line.split()[0] in ("PASS", "INFO", "SKIP", "FAIL:", "PASS:", "gpu") for line in lines), lines
    verdicts = {line.split(":")[0] for line in lines}
    assert {"INFO cuda", "PASS install from a clean copy", "PASS fr1_rpy ATE on cpu vs cpu",
            "PASS demo ATE on cpu vs cpu", "INFO fps exact masks", "INFO fps residual", "INFO fps exact + residual",
            "PASS long demo hash map", "PASS hash map growth"} <= verdicts
    assert verdicts & {"SKIP onnxruntime CUDA provider", "PASS onnxruntime CUDA provider"}
    assert lines[-2] == "PASS: every check"
