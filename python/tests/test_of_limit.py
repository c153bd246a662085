"""scripts/of_limit.py: one campaign's controllers over another campaign's limit."""

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "of_limit.py"


def campaign(d, name, rows):
    d.mkdir()
    (d / "campaign.json").write_text(json.dumps({"name": name, "cases": 3}))
    (d / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def row(case, controller, outcome, drop):
    return {
        "case": case,
        "values": {"turn.speed": 25.0 + case},
        "plant": "S",
        "controller": controller,
        "outcome": outcome,
        "speed_drop_mps": drop,
    }


def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True)


def limit_campaign(d):
    campaign(
        d,
        "with-limit",
        [
            row(0, "rider", "fall", None),
            row(0, "limit", "held", 10.0),
            row(1, "rider", "held", 3.0),
            row(1, "limit", "held", 4.0),
            row(2, "rider", "held", 2.0),
            row(2, "limit", "error", None),
        ],
    )


def test_fractions_are_the_campaigns_a_fall_counting_zero(tmp_path):
    limit_campaign(tmp_path / "lim")
    campaign(
        tmp_path / "sub",
        "honest",
        [
            row(0, "rider", "fall", None),
            row(0, "mpc", "held", 5.0),
            row(1, "rider", "held", 3.0),
            row(1, "mpc", "near_fall", 1.0),
            row(2, "rider", "held", 2.0),
            row(2, "mpc", "held", 2.0),
        ],
    )
    page = tmp_path / "page.md"
    page.write_text("a\n<!-- of-limit:honest:begin -->\nold\n<!-- of-limit:honest:end -->\nb\n")
    p = run(tmp_path / "sub", tmp_path / "lim", "--write", page)
    assert p.returncode == 0, p.stderr
    lines = {l.split("|")[2].strip(): l for l in p.stdout.splitlines() if l.startswith("| S |")}
    # mpc: 5/10 held and a near fall (0); case 2 has no limit. The summary's
    # quantiles (nearest rank, half away from zero): median 0.5, p10 0.
    assert "| 2 | 0.500 / 0.000 / 0.000 | 0 | - |" in lines["mpc"]
    # rider: a fall (0) and 3/4.
    assert "| 2 | 0.750 / 0.000 / 0.000 | 0 | - |" in lines["rider"]
    text = page.read_text()
    assert "old" not in text and "0.500 / 0.000 / 0.000" in text and text.endswith("end -->\nb\n")


def test_a_speed_drop_above_the_limit_is_named(tmp_path):
    limit_campaign(tmp_path / "lim")
    campaign(tmp_path / "sub", "s", [row(1, "rider", "held", 3.0), row(1, "mpc", "held", 4.5)])
    p = run(tmp_path / "sub", tmp_path / "lim")
    assert p.returncode == 0, p.stderr
    assert "| S | mpc | 1 | 1.125 / 1.125 / 1.125 | 1 | 1 |" in p.stdout


def test_another_truth_is_refused(tmp_path):
    limit_campaign(tmp_path / "lim")
    campaign(tmp_path / "sub", "s", [row(1, "rider", "held", 3.1)])
    p = run(tmp_path / "sub", tmp_path / "lim")
    assert p.returncode != 0 and "not the same truth" in p.stderr
    campaign(tmp_path / "other", "s", [{**row(1, "rider", "held", 3.0), "values": {"turn.speed": 99.0}}])
    p = run(tmp_path / "other", tmp_path / "lim")
    assert p.returncode != 0 and "axis values" in p.stderr
