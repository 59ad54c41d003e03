import torch

from ampkit.rl.gae import compute_gae


def _reference_gae(rewards, values, next_values, terminated, dones, gamma, lam):
    """Plain per-env, per-step loop, written independently of the vectorised version."""
    T, N = rewards.shape
    adv = [[0.0] * N for _ in range(T)]
    for n in range(N):
        running = 0.0
        for t in reversed(range(T)):
            bootstrap = 0.0 if terminated[t][n] else gamma * float(next_values[t][n])
            delta = float(rewards[t][n]) + bootstrap - float(values[t][n])
            running = delta + (0.0 if dones[t][n] else gamma * lam * running)
            adv[t][n] = running
    return torch.tensor(adv)


def test_gae_matches_hand_loop_with_terminations_and_timeouts():
    g = torch.Generator().manual_seed(0)
    T, N = 9, 4
    rewards, values, next_values = (torch.randn(T, N, generator=g) for _ in range(3))
    terminated = torch.zeros(T, N, dtype=torch.bool)
    time_outs = torch.zeros(T, N, dtype=torch.bool)
    terminated[2, 0] = terminated[6, 1] = True
    time_outs[4, 0] = time_outs[3, 2] = time_outs[8, 3] = True
    dones = terminated | time_outs
    adv, ret = compute_gae(rewards, values, next_values, terminated, dones, 0.97, 0.9)
    want = _reference_gae(rewards, values, next_values, terminated, dones, 0.97, 0.9)
    assert torch.allclose(adv, want, atol=1e-5)
    assert torch.allclose(ret, want + values, atol=1e-5)


def test_single_step_values_by_hand():
    r = torch.tensor([[1.0, 1.0, 1.0]])
    v = torch.tensor([[0.5, 0.5, 0.5]])
    nv = torch.tensor([[2.0, 2.0, 2.0]])
    term = torch.tensor([[False, True, False]])
    done = torch.tensor([[False, True, True]])  # env 2 timed out
    adv, _ = compute_gae(r, v, nv, term, done, 0.9, 0.95)
    # running: 1 + 0.9*2 - 0.5 = 2.3 ; terminated: 1 - 0.5 = 0.5 ; time-out bootstraps: 2.3
    assert torch.allclose(adv, torch.tensor([[2.3, 0.5, 2.3]]))


def test_timeout_bootstraps_but_termination_does_not():
    # Two steps, episode boundary after step 0; step 1 belongs to a new episode.
    r = torch.tensor([[0.0], [10.0]])
    v = torch.tensor([[0.0], [0.0]])
    nv = torch.tensor([[4.0], [0.0]])
    timeout = compute_gae(r, v, nv, torch.tensor([[False], [False]]), torch.tensor([[True], [False]]), 0.5, 1.0)[0]
    term = compute_gae(r, v, nv, torch.tensor([[True], [False]]), torch.tensor([[True], [False]]), 0.5, 1.0)[0]
    assert timeout[0, 0].item() == 2.0  # gamma * V(terminal obs), nothing from the next episode's 10
    assert term[0, 0].item() == 0.0
    # Without a boundary the next reward leaks in: delta_0 = 0.5*4 = 2, delta_1 = 10, A_0 = 2 + 0.5*10 = 7
    cont = compute_gae(r, v, nv, torch.tensor([[False], [False]]), torch.tensor([[False], [False]]), 0.5, 1.0)[0]
    assert cont[0, 0].item() == 7.0


def test_lambda_one_gives_discounted_returns():
    r = torch.tensor([[1.0], [2.0], [3.0]])
    v = torch.zeros(3, 1)
    nv = torch.zeros(3, 1)
    f = torch.zeros(3, 1, dtype=torch.bool)
    _, ret = compute_gae(r, v, nv, f, f, 0.5, 1.0)
    assert torch.allclose(ret[:, 0], torch.tensor([1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3.0]))
