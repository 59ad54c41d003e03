"""Outputs into folders that do not exist yet (found by the command-line fuzzer, issue 18).

Not in ``test_fuzz_cli_regressions.py``: its module-wide ``stubbed`` fixture replaces the work these commands do.
"""

import json


def test_outputs_in_folders_still_to_be_made_are_written(tmp_path, capsys):
    """`motion retarget --report` and `sim mjcf --out` into a folder that does not exist yet: both options are
    checked as writable (check_output: missing folders are made), but the writes then raised a raw
    FileNotFoundError, the first after the clip was written."""
    from ampkit.cli import main

    rep, xml = tmp_path / "new" / "deeper" / "r.json", tmp_path / "new2" / "h.xml"
    argv = ["motion", "retarget", "humanoid3d_walk", "-o", str(tmp_path / "rt.npz"), "--character", "humanoid",
            "--fps", "10", "--no-cleanup", "--report", str(rep)]  # fmt: skip
    assert main(argv) == 0
    assert json.loads(rep.read_text())["speed"] > 0.5  # the walk clip's 1.0 m/s or so, retargeted onto itself
    assert main(["sim", "mjcf", "humanoid", "--out", str(xml)]) == 0
    assert "<mujoco" in xml.read_text()
