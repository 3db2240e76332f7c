"""The package and the command line give the same results. PENDUBOT_CLI names the
binary (`.ci/run` sets it to the headless build)."""

import json
import os
import subprocess

import numpy as np
import pytest

import pendubot_lab as pl

CLI = os.environ.get("PENDUBOT_CLI")
needs_cli = pytest.mark.skipif(not CLI, reason="PENDUBOT_CLI names the pendubot binary; .ci/run sets it")


@needs_cli
@pytest.mark.parametrize("scenario", ["book-sim", "dfki-pendubot"])
def test_simulate_gives_the_command_lines_report_and_trace_to_the_bit(scenario, tmp_path):
    csv = tmp_path / "trace.csv"
    cli = subprocess.run(
        [CLI, "simulate", "--scenario", scenario, "--duration", "3", "--csv", str(csv)],
        capture_output=True,
        text=True,
        check=True,
    )
    run = pl.simulate(scenario, duration=3.0)
    assert cli.stdout == run["report"]
    rows = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=(0, 1, 2, 3, 4, 5, 6), dtype=float)
    assert np.array_equal(rows[:, 0], run["t"])
    assert np.array_equal(rows[:, 1:5], run["x"])
    assert np.array_equal(rows[:, 5], run["tau"])
    assert np.array_equal(rows[:, 6], run["energy_error"])


@needs_cli
def test_robustness_gives_the_command_lines_json(tmp_path):
    out = tmp_path / "scores.json"
    subprocess.run(
        [CLI, "robustness", "--scenario", "dfki-pendubot", "--protocol", "dfki-v1", "--json", str(out)],
        capture_output=True,
        check=True,
    )
    assert pl.robustness("dfki-pendubot", protocol="dfki-v1")["scores"] == json.loads(out.read_text())
