"""config.json fuzzed (issue 18): every mutated run config loads or ends in ampkit's ConfigError naming the file.

The default suite runs 200 inputs; the ``slow`` test 10,000.
"""

import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

from ampkit.errors import ConfigError
from ampkit.train.config import TrainConfig, load_config, resolved, to_dict
from ampkit.train.recipes import make_config

set_hypothesis_home_dir(tempfile.mkdtemp(prefix="ampkit-hypothesis-"))
_COMMON = dict(deadline=None, derandomize=True, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
_DIR = Path(tempfile.mkdtemp(prefix="ampkit-fuzz-config-"))
_BASES = [to_dict(resolved(make_config(e))) for e in ("toy-style", "humanoid-multistyle", "quadruped-robust")]
_RUNS = [0]

scalars = st.none() | st.booleans() | st.integers(-(10**20), 10**20) | st.text(max_size=8)
json_values = st.recursive(
    scalars | st.floats(allow_nan=True, allow_subnormal=False),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)


def _paths(d: object, prefix: tuple = ()) -> list[tuple]:
    """Every key path into nested dicts and lists."""
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def config_text(draw: st.DrawFn) -> str:
    """A saved run config, then a few edits: values replaced, keys deleted or added, text cut or flipped."""
    data = json.loads(json.dumps(draw(st.sampled_from(_BASES))))
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths))
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["replace", "delete", "add", "nudge"]))
        if op == "replace":
            parent[path[-1]] = draw(json_values)
        elif op == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(json_values)
        elif op == "nudge" and isinstance(parent[path[-1]], int | float) and not isinstance(parent[path[-1]], bool):
            parent[path[-1]] = parent[path[-1]] * draw(st.sampled_from([-1, 0, 0.5, 1e9, math.inf]))
    text = json.dumps(data)
    cut = draw(st.sampled_from(["none", "none", "truncate", "flip"]))
    if cut == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif cut == "flip":
        i = draw(st.integers(0, len(text) - 1))
        text = text[:i] + chr(draw(st.integers(0, 0x2FF))) + text[i + 1 :]
    return text


def _fuzz(text: str) -> None:
    _RUNS[0] += 1
    path = _DIR / "config.json"
    path.write_text(text, errors="surrogatepass")
    try:
        cfg = load_config(path)
    except ConfigError as e:
        assert type(e) is ConfigError and str(e).startswith(str(path)), f"{type(e).__name__}: {e}"
        return
    except Exception as e:  # anything else is a defect
        raise AssertionError(f"raw {type(e).__name__} from load_config: {e}\n{text[:400]}") from None
    assert isinstance(cfg, TrainConfig)


@settings(max_examples=200, **_COMMON)
@given(config_text())
def test_fuzz_config_json(text):
    _fuzz(text)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_fuzz_config_json_10k():
    _RUNS[0] = 0
    settings(max_examples=10_000, **_COMMON)(given(config_text())(_fuzz))()
    assert _RUNS[0] >= 10_000


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda d: d.update(total_steps="many"), "total_steps: expected an integer, got 'many'"),
        (lambda d: d["ppo"].update(gamma=[0.9]), "ppo.gamma: expected a number, got [0.9]"),
        (lambda d: d["amp"].update(hidden=[256, "x"]), "amp.hidden[1]: expected an integer, got 'x'"),
        (lambda d: d["env_config"].update(type="Robot"), "env_config.type 'Robot' is unknown"),
        (lambda d: d["env_config"].update(rsi_prob=True), "env_config.rsi_prob: expected a number, got True"),
        (lambda d: d.update(speed=3), "unknown config fields ['speed']"),
        (lambda d: d["ppo"].update(learning_rate=-1.0), "ppo.learning_rate"),
    ],
)
def test_bad_fields_are_named(tmp_path, edit, message):
    data = to_dict(resolved(make_config("humanoid-imitate")))
    edit(data)
    (tmp_path / "config.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError) as e:
        load_config(tmp_path / "config.json")
    assert str(e.value).startswith(str(tmp_path / "config.json")) and message in str(e.value), str(e.value)


def test_integral_floats_are_accepted_where_an_integer_is_expected(tmp_path):
    data = to_dict(resolved(make_config("toy-style")))
    data["total_steps"] = 1e5
    (tmp_path / "config.json").write_text(json.dumps(data))
    assert load_config(tmp_path / "config.json").total_steps == 100_000
