"""Same-seed fingerprints of a few training iterations per environment (issue 13: before/after a refactor).

.venv/bin/python benchmarks/fingerprint.py [ENV ...] > after.txt   # run at two commits, then diff
"""

import json
import sys

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

envs = sys.argv[1:] or ["toy-style", "toy-multistyle", "humanoid-imitate", "humanoid-multistyle"]
out = {}
for name in envs:
    toy = name.startswith("toy")
    over = {"seed": 3, "eval_every": 0, "num_envs": 16 if not toy else 64, "rollout_steps": 8 if not toy else 32}
    cfg = make_config(name, **over)
    iters = 6 if not toy else 20
    cfg = make_config(name, **{**over, "total_steps": iters * cfg.num_envs * cfg.rollout_steps})
    tr = Trainer(cfg)
    for _ in range(iters):
        st = tr.iterate()
    s = sum(float(p.double().abs().sum()) for p in tr.policy.parameters())
    keys = sorted(k for k in st if k.startswith(("disc", "reward", "train/")))
    out[name] = {"policy_abs_sum": s, **{k: st[k] for k in keys}}
    print(name, json.dumps(out[name]), flush=True)
