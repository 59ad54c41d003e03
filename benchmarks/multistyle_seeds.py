"""toy-multistyle figures per seed, measured as tests/learning/test_multistyle.py does (issue 13: before/after).

PYTHONPATH=CHECKOUT/src .venv/bin/python benchmarks/multistyle_seeds.py CHECKOUT 0,1,2
"""

import json
import sys

import torch

sys.path.insert(0, sys.argv[1] + "/tests/learning")
from test_multistyle import rollout_under_command

import ampkit
from ampkit.envs.toy_multistyle import ToyMultiStyleEnv
from ampkit.eval.metrics import style_distance
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

print("ampkit from", ampkit.__file__)
for seed in [int(s) for s in sys.argv[2].split(",")]:
    t = Trainer(make_config("toy-multistyle", seed=seed))
    t.train(progress=False)
    ref = ToyMultiStyleEnv(4, seed=7).sample_reference_amp_obs_styles(4000)
    out = {"seed": seed}
    for s in (0, 1):
        w, ret = rollout_under_command(t.policy, s)
        out[f"cmd{s}_d_own"] = round(style_distance(w, ref[s]), 2)
        out[f"cmd{s}_d_other"] = round(style_distance(w, ref[1 - s]), 2)
        out[f"cmd{s}_return"] = round(ret, 1)
    clf = fit_style_classifier(ToyMultiStyleEnv(4, seed=11).sample_reference_amp_obs_styles(2000), steps=200)
    cm, rc = [], []
    for s in (0, 1):
        w, _ = rollout_under_command(t.policy, s, steps=50)
        cm.append(torch.full((w.shape[0],), s))
        rc.append(clf.predict(w))
    m = confusion_matrix(torch.cat(cm), torch.cat(rc), 2)
    out["confusion_diag"] = [round(float(m[0, 0]), 3), round(float(m[1, 1]), 3)]
    print(json.dumps(out), flush=True)
