"""Imports flow one way (DESIGN §2): a module never imports from a layer above its own.

motion's skeleton and URDF tree -> characters -> motion's clips and formats -> sim -> features
-> envs -> adversarial / rl -> eval -> structured -> train -> commands, export and cli.
"""

import ast
from pathlib import Path

import ampkit

ROOT = Path(ampkit.__file__).parent

#: (module prefix, layer); the longest matching prefix wins.
LAYERS = {
    "ampkit.rotations": 0, "ampkit.state": 0, "ampkit.errors": 0, "ampkit.nn": 0, "ampkit.atomic": 0,
    "ampkit.motion.skeleton": 1, "ampkit.motion.urdf": 1,
    "ampkit.characters": 2,
    "ampkit.sim.state_map": 2,  # depends on the skeleton alone; retargeting (layer 3) uses it
    "ampkit.sim.ground": 2,  # MuJoCo floor distances alone; retargeting's clean-up uses them
    "ampkit.eval.motion_metrics": 2, "ampkit.eval.stance": 2,  # numpy alone; planted clips (motion) use them
    "ampkit.motion": 3, "ampkit.retarget": 3, "ampkit.retarget.report": 8, "ampkit.retarget.commands": 11,
    "ampkit.sim": 4,
    "ampkit.features": 5,
    "ampkit.envs": 6,
    "ampkit.adversarial": 7, "ampkit.rl": 7,
    "ampkit.eval": 8,
    "ampkit.structured": 9,
    "ampkit.train": 10,
    "ampkit.export": 11, "ampkit.cli": 11, "ampkit.motion.commands": 11, "ampkit.eval.commands": 11,
    "ampkit.train.commands": 11, "ampkit.structured.commands": 11,
}  # fmt: skip

#: packages of one layer that must not import each other either
SIBLINGS = (("ampkit.adversarial", "ampkit.rl"),)


def layer(module: str) -> int | None:
    """The layer of ``ampkit.x.y`` (None for ``ampkit`` itself and for other packages)."""
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len, default=None)
    return None if best is None else LAYERS[best]


def upward_imports(module: str, source: str) -> list[str]:
    """``"a -> b"`` for each import in ``source`` (module ``module``) of a higher layer."""
    me = layer(module)
    bad = []
    for node in ast.walk(ast.parse(source)):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            other = layer(name)
            if me is not None and other is not None and other > me:
                bad.append(f"{module} -> {name}")
            for pair in SIBLINGS:
                mine = [p for p in pair if module == p or module.startswith(p + ".")]
                theirs = [p for p in pair if name == p or name.startswith(p + ".")]
                if mine and theirs and mine != theirs:
                    bad.append(f"{module} -> {name}")
    return bad


def test_no_module_imports_from_a_layer_above():
    bad = []
    for f in sorted(ROOT.rglob("*.py")):
        parts = f.relative_to(ROOT).with_suffix("").parts
        module = ".".join(("ampkit", *parts)).removesuffix(".__init__")
        bad += upward_imports(module, f.read_text())
    assert bad == []


def test_the_check_catches_an_upward_import():
    assert upward_imports("ampkit.sim.randomize", "from ampkit.envs.randomization import X") == [
        "ampkit.sim.randomize -> ampkit.envs.randomization"
    ]
    assert upward_imports("ampkit.envs.toy_style", "def f():\n    import ampkit.train.trainer\n") == [
        "ampkit.envs.toy_style -> ampkit.train.trainer"
    ]
    assert upward_imports("ampkit.train.trainer", "from ampkit.envs import make_env") == []
    assert upward_imports("ampkit.rl.policy", "from ampkit.adversarial.networks import mlp") == [
        "ampkit.rl.policy -> ampkit.adversarial.networks"
    ]
    assert upward_imports("ampkit.rl.policy", "from ampkit.nn import mlp") == []
    assert layer("ampkit.motion.skeleton") < layer("ampkit.characters") < layer("ampkit.motion.library")


def test_no_source_file_over_500_lines():
    long = {str(f.relative_to(ROOT)): n for f in ROOT.rglob("*.py") if (n := len(f.read_text().splitlines())) > 500}
    assert long == {}
