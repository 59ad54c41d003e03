"""``ampkit motion retarget`` and ``ampkit motion import`` of a foreign skeleton, end to end."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ampkit.cli import main
from ampkit.motion.clip import load_clip
from ampkit.motion.formats import dog_json
from ampkit.motion.formats.bvh import read_bvh
from ampkit.retarget.source import clip_poses, source_from_bvh

_SIDES = (("right", "Right"), ("left", "Left"))
_BONES = {"root": "Hips", "chest": "Spine1", "neck": "Neck"} | {
    f"{s}_{b}": f"{S}{n}"
    for s, S in _SIDES
    for b, n in (("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot"), ("shoulder", "Arm"), ("elbow", "ForeArm"))
}


@pytest.mark.skipif(not dog_json.available_clips()[0], reason=dog_json.available_clips()[1] or "no dog clips")
def test_retarget_dog_trot_onto_the_a1(tmp_path, capsys):
    out, rep = tmp_path / "a1_trot.npz", tmp_path / "report.json"
    assert main(["motion", "retarget", "dog_trot", "--character", "a1", "-o", str(out), "--report", str(rep)]) == 0
    clip = load_clip(out)
    assert clip.character.name == "a1" and clip.num_frames == 17  # 0.533 s at 30 fps
    r = json.loads(rep.read_text())
    assert r["limit_violations"] == 0 and r["penetration_after"] < 1e-9
    # the root's travel scales with the body: 0.821 x dog_trot's 1.756 m/s
    assert r["speed"] == pytest.approx(r["scale"] * 1.756, rel=0.01)
    # the clean-up pins feet slower than 0.3 m/s only: a toe just off its pin still drags along the floor, so the
    # trot's planted toes still slide (measured +0.128 m/s; +0.140 before phases over the loop's wrap were one)
    assert r["stance"]["foot_speed"] > 0.1
    out = capsys.readouterr().out
    assert "laikago -> a1 map (13 bodies)" in out and "planted feet move +0.1" in out


def test_import_a_mixamo_bvh_retargets_it(tmp_path, capsys):
    """Our walk exported as BVH, bones renamed as Mixamo names them: through the built-in map, then a map file."""
    bvh = tmp_path / "walk.bvh"
    assert main(["motion", "export", "humanoid3d_walk", "-o", str(bvh)]) == 0
    text = bvh.read_text()
    for body, bone in _BONES.items():
        text = re.sub(rf"\b(ROOT|JOINT) {body}\b", rf"\1 mixamorig:{bone}", text)
    bvh.write_text(text)
    capsys.readouterr()
    # the export ends the arms in End Sites (the wrists are fixed bodies): the built-in map asks for Hand bones
    assert source_from_bvh(read_bvh(bvh)).name == "walk"  # the file's stem, not its path
    assert main(["motion", "import", str(bvh), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert "names bones ['RightHand', 'LeftHand'] that the file lacks" in err and "mixamorig:Hips" in err
    mp = tmp_path / "map.toml"
    ends = ['right_wrist = "RightForeArm_end"', 'left_wrist = "LeftForeArm_end"']
    lines = [f'{b} = "{n}"' for b, n in _BONES.items()] + ends
    mp.write_text("[bodies]\n" + "\n".join(lines) + "\n")
    out = tmp_path / "walk.npz"
    assert main(["motion", "import", str(bvh), "-o", str(out), "--map", str(mp)]) == 0
    printed = capsys.readouterr().out
    assert "13 bones onto humanoid" in printed and "joint-limit violations 0" in printed
    got, ref = load_clip(out), load_clip("humanoid3d_walk")
    assert got.num_frames == ref.num_frames  # both 30 fps over 1.267 s
    p1, p0 = clip_poses(got)[0], clip_poses(ref)[0]
    # the clean-up lifts the clip's feet out of the floor (they sink 2 cm in the DeepMimic clip): compare the
    # horizontal paths, every frame but the last (the export's last frame is the wrapped first one)
    drift = np.linalg.norm((p1 - p0)[:-1, :, :2], axis=-1)
    assert np.median(drift) < 0.01 and drift[:, 0].max() < 0.02
