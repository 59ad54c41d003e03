"""The skill-table benchmark's RESULTS writer (benchmarks/skill_table.py): rows replaced by clip and seed."""

from bench_modules import benchmark_module


def _skill_table():
    return benchmark_module("skill_table")


def test_rows_go_into_their_section_and_replace_the_same_clip_and_seed():
    st = _skill_table()
    text = "# Results\n\n## Other\n\nkeep me\n"
    text = st.upsert_rows(text, {"walk|0": "| walk | 0 | old |", "run|0": "| run | 0 | r |"})
    text = st.upsert_rows(text, {"walk|0": "| walk | 0 | new |", "walk|1": "| walk | 1 | w1 |"})
    lines = text.splitlines()
    rows = [ln for ln in lines if ln.startswith("| walk") or ln.startswith("| run")]
    assert rows == ["| run | 0 | r |", "| walk | 0 | new |", "| walk | 1 | w1 |"]
    assert lines.count(st.SECTION) == 1 and "keep me" in lines
    assert lines.index("keep me") < lines.index(st.SECTION) < lines.index("| run | 0 | r |")


def test_another_character_gets_its_own_section_that_names_it():
    st = _skill_table()
    text = st.upsert_rows("", {"walk|0": "| walk | 0 | h |"})
    text = st.upsert_rows(text, {"a1_dog_trot|0": "| a1_dog_trot | 0 | a |"}, "a1-imitate")
    title, header = st.section("a1-imitate")
    lines = text.splitlines()
    start = lines.index(title)
    assert lines[start + 2].startswith("`a1-imitate` trained") and "humanoid" not in lines[start + 2]
    assert lines[start + 4] == st.HEADER[4] and lines[start + 6] == "| a1_dog_trot | 0 | a |"
    assert lines.index("| walk | 0 | h |") < start  # the humanoid's row stays in the skill table
    assert st.clip_name("run") == "humanoid3d_run" and st.clip_name("a1_dog_trot", "a1-imitate") == "a1_dog_trot"


def test_rows_go_into_the_skill_table_not_a_later_table_of_the_section():
    st = _skill_table()
    text = st.upsert_rows("", {"walk|0": "| walk | 0 | w |"})
    text += "\nA pilot of jump:\n\n| start (s) | 0.0 |\n|---|---:|\n| fall rate | 0.03 |\n\nSo it goes.\n"
    text = st.upsert_rows(text, {"backflip|0": "| backflip | 0 | b |"})
    lines = text.splitlines()
    assert lines.index("| backflip | 0 | b |") == lines.index("| walk | 0 | w |") + 1
    assert lines[lines.index("| start (s) | 0.0 |") + 2] == "| fall rate | 0.03 |" and lines[-1] == "So it goes."
