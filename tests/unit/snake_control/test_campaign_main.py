"""snake-campaign's command line (snake_control.campaign.main): its refusals, in one line and
exit code 2, before any stack starts."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

from snake_control.campaign.config import CampaignConfig
from snake_control.campaign.results import write_trials
from tests.support.campaign_rows import trial_row


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "snake_control.executables", "campaign",
                           *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)


def test_refused_configuration_exits_2_before_anything_starts(tmp_path: Path) -> None:
    config = tmp_path / "c.yaml"
    config.write_text("pressures_MPa: [0.4, 0.7]\n")
    done = _cli("--config", str(config), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode == 2, done
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "pressures_MPa = 0.7" in lines[0] and "0.65" in lines[0], lines
    assert not (tmp_path / "out").exists()
    assert "started" not in done.stdout and "stack" not in done.stdout


def test_an_existing_campaign_needs_resume(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    write_trials(out / "trials.csv", [trial_row("forward", 0.4, 1, 0.01)])
    done = _cli("--out", str(out), cwd=tmp_path)
    assert done.returncode == 2 and "--resume" in done.stderr, done
    (out / "campaign.yaml").write_text(yaml.safe_dump({**CampaignConfig().as_dict(),
                                                       "trials": 5}))
    done = _cli("--out", str(out), "--resume", cwd=tmp_path)
    assert done.returncode == 2, done
    assert "trials = 3" in done.stderr and "ran trials = 5" in done.stderr, done.stderr
    done = _cli("--out", str(out), "--hardware", "--parallel", "2", cwd=tmp_path)
    assert done.returncode == 2 and "--parallel" in done.stderr, done.stderr
