import json
import subprocess
import sys

import pytest

from pushstep.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "pushstep.cli", *args], capture_output=True, text=True, timeout=300)


def test_info_json(tmp_path):
    out = tmp_path / "info.json"
    assert main(["info", "--json", str(out)]) == 0
    info = json.loads(out.read_text())
    assert 70 <= info["mass_kg"] <= 75 and 1.7 <= info["height_m"] <= 1.8
    assert 0.75 <= info["neutral_hand_height_m"] <= 0.85
    assert {"dof", "bodies", "timestep_s", "control_hz"} <= set(info)


def test_push_pd_hold_stands_without_push_and_falls_at_200N(tmp_path):
    quiet, strong = tmp_path / "quiet.json", tmp_path / "strong.json"
    assert main(["push", "--policy", "none", "--force", "0", "--seconds", "10", "--json", str(quiet)]) == 0
    assert main(["push", "--policy", "none", "--force", "200", "--duration", "1", "--json", str(strong)]) == 0
    quiet, strong = json.loads(quiet.read_text()), json.loads(strong.read_text())
    assert quiet["fell"] is False and quiet["fall_time_s"] is None and quiet["steps"] == 0
    assert strong["fell"] is True and strong["fall_time_s"] > 1.0
    assert strong["impulse_Ns"] == pytest.approx(200.0, rel=1e-6)
    assert len(strong["com"]) == len(strong["com_velocity"]) == 150
    assert len(strong["com"][0]) == 3


@pytest.mark.parametrize("args, field", [
    (["push", "--force", "nan"], "force"),
    (["push", "--force", "inf"], "force"),
    (["push", "--force", "-5"], "force"),
    (["scene", "--layout", "line", "--agents", "3", "--spacing", "-1"], "spacing"),
    (["scene", "--layout", "blob"], "layout"),
    (["scene", "--layout", "line", "--agents", "0"], "agents"),
    (["scene", "--layout", "crowd", "--agents", "20", "--density", "40"], "density"),
    (["eval", "turnback", "--offsets", "200"], "offsets"),
])
def test_bad_input_is_one_line_exit_2_and_no_json(tmp_path, args, field):
    out = tmp_path / "bad.json"
    result = run(*args, "--json", str(out))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in result.stderr
    assert not out.exists() and not list(tmp_path.iterdir())


def test_scene_command_reports_layout(tmp_path):
    out = tmp_path / "scene.json"
    assert main(["scene", "--layout", "crowd", "--agents", "12", "--density", "2.5", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    assert payload["agents"] == 12 and len(payload["positions"]) == 12


def test_bench_physics_and_crowd_keys(tmp_path):
    out = tmp_path / "b.json"
    assert main(["bench", "physics", "--agents", "2", "--seconds", "0.2", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    assert payload["raw_physics_steps_per_s"] > 0 and payload["ratio"] > 0
    assert main(["bench", "crowd", "--agents", "4", "8", "--seconds", "0.2", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["agents"] for r in rows] == [4, 8]
    assert all(r["real_time_factor"] > 0 and r["us_per_agent_step"] > 0 for r in rows)


def test_eval_turnback_on_the_shipped_policy(tmp_path):
    out = tmp_path / "turnback.json"
    assert main(["eval", "turnback", "--offsets", "30", "-30", "--seconds", "0.5", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["offsets_deg"] == [30.0, -30.0] and len(result["final_deg"]) == 2
    assert {"undone_fraction", "mean_undone_fraction", "fell", "foot_lift_offs", "policy"} <= set(result)
