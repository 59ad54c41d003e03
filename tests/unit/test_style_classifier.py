"""The independent style classifier and the confusion matrix."""

import torch
from scipy.spatial import cKDTree

from ampkit.envs.toy_multistyle import ToyMultiStyleEnv
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier


def test_confusion_matrix_by_hand():
    commanded = torch.tensor([0, 0, 0, 0, 1, 1])
    recognised = torch.tensor([0, 0, 0, 1, 1, 1])
    m = confusion_matrix(commanded, recognised, 3)
    expected = torch.tensor([[0.75, 0.25, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    assert torch.equal(m, expected)


def test_classifier_separates_the_toy_styles_on_held_out_reference_windows():
    env = ToyMultiStyleEnv(4, seed=0)
    train = env.sample_reference_amp_obs_styles(1000)
    test = env.sample_reference_amp_obs_styles(1000)
    clf = fit_style_classifier(train, steps=200)
    commanded = torch.cat([torch.full((1000,), s) for s in sorted(test)])
    recognised = clf.predict(torch.cat([test[s] for s in sorted(test)]))
    m = confusion_matrix(commanded, recognised, 2)
    assert m.diagonal().min() > 0.97
    # Random motion (uniform velocities in [-2, 2]^4) goes to the style whose reference windows lie
    # nearest: the zig-zag (style 0, windows near (0, +-1, 0, -+1)) has two mirror-image modes, the glide
    # (near (1.5, 0, 1.5, 0)) one, so most of the box is nearer the zig-zag. The expected share is that of
    # the nearest reference window (standardised features, scipy's k-d tree): 0.80; the MLP gave 0.81
    # (seeds 0-2: within 0.045 of it).
    noise = torch.rand(2000, 4) * 4 - 2
    share = (clf.predict(noise) == 0).double().mean().item()
    x = torch.cat([train[0], train[1]]).double().numpy()
    mean, std = x.mean(0), x.std(0, ddof=1)
    _, nearest = cKDTree((x - mean) / std).query((noise.double().numpy() - mean) / std)
    expected = float((nearest < len(train[0])).mean())
    assert abs(expected - 0.80) < 0.03 and abs(share - expected) < 0.05


def test_a_feature_no_reference_varies_does_not_decide_the_style():
    # two styles apart in features 0-4; feature 5 is 0 in every reference window (a neck the clips hold).
    # Standardised by a spread of 1e-6 it was the classifier's loudest input, through untrained weights:
    # a policy like style 0 moving it by 0.01 was recognised as style 0 in 0% of windows for 3 of 4 seeds.
    g = torch.Generator().manual_seed(0)
    ref = {s: torch.randn(500, 6, generator=g) * 0.3 + torch.tensor([2.0 * s] * 5 + [0.0]) for s in (0, 1)}
    for s in ref:
        ref[s][:, 5] = 0.0
    like0 = torch.randn(400, 6, generator=g) * 0.3
    for seed in range(4):
        clf = fit_style_classifier(ref, steps=100, seed=seed)
        for nudge in (0.01, -0.01):
            moved = like0.clone()
            moved[:, 5] = nudge
            assert (clf.predict(moved) == 0).double().mean() > 0.95, (seed, nudge)


def test_fitting_leaves_the_global_generator_where_it_was():
    # the evaluations seeded torch's global generator, which the trainer's checkpoint saves (torch_rng)
    from ampkit.eval.metrics import classifier_auc
    from ampkit.eval.style_classifier import fit_style_classifier

    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(64, 5, generator=g), torch.randn(64, 5, generator=g) + 1.0
    torch.manual_seed(1234)
    expected = torch.rand(3)
    torch.manual_seed(1234)
    fit_style_classifier({"a": a, "b": b}, steps=5)
    classifier_auc(a, b, steps=5)
    torch.testing.assert_close(torch.rand(3), expected, rtol=0, atol=0)
    # and the fit itself is still seeded: twice the same
    first, second = (fit_style_classifier({"a": a, "b": b}, steps=5).net.state_dict() for _ in range(2))
    for k in first:
        torch.testing.assert_close(first[k], second[k], rtol=0, atol=0)
