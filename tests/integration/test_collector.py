"""collect_rollout's bootstrap values: V of the state each step ended in, the critic run once per state.

Where no episode ended, a step's next value is the next step's own value; where one ended (a fall or
the time limit), the critic's value of the terminal observation. Checked against the critic run here
on every step's terminal observation, recorded from the environment.
"""

import torch

from ampkit.rl.storage import RolloutStorage
from ampkit.train.collector import Episodes, collect_rollout
from ampkit.train.health import HealthCounter
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer


def test_next_values_are_the_critic_on_each_terminal_observation():
    t = Trainer(make_config("humanoid-imitate", num_envs=16, rollout_steps=40, seed=3))
    env, policy = t.env, t.policy
    recorded: list[tuple[torch.Tensor, torch.Tensor]] = []
    step = env.step

    def recording_step(actions):
        out = step(actions)
        recorded.append((out[3]["terminal_obs"].clone(), out[2].clone()))
        return out

    env.step = recording_step
    st = RolloutStorage(40, 16, env.obs_dim, env.action_dim, env.amp_obs_dim)
    ids = torch.zeros(40, 16, dtype=torch.long)
    gen = torch.Generator().manual_seed(0)
    collect_rollout(policy, env, env.reset(), st, ids, Episodes(torch.zeros(16), torch.zeros(16)), gen,
                    HealthCounter(3))  # fmt: skip
    dones = torch.stack([d for _, d in recorded])
    assert 0 < int(dones.sum()) < dones.numel()  # an untrained humanoid falls within 40 steps: both kinds occur
    with torch.no_grad():
        expected = torch.stack([policy.value(obs) for obs, _ in recorded])
    torch.testing.assert_close(st.next_values, expected, rtol=1e-5, atol=1e-5)
    # where no episode ended, the next value is the next step's own value
    torch.testing.assert_close(st.next_values[:-1][~dones[:-1]], st.values[1:][~dones[:-1]], rtol=1e-5, atol=1e-5)
