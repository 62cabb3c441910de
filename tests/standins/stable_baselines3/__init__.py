"""A stand-in for Stable-Baselines3's DQN: it takes exactly the real one's keyword parameters
(2.9's signature), steps the environment with random actions for its budget, and predicts
the first action everywhere."""

import numpy as np

PARAMETERS = {
    "learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "train_freq",
    "gradient_steps", "replay_buffer_class", "replay_buffer_kwargs", "optimize_memory_usage", "n_steps",
    "target_update_interval", "exploration_fraction", "exploration_initial_eps", "exploration_final_eps",
    "max_grad_norm", "stats_window_size", "tensorboard_log", "policy_kwargs", "verbose", "seed", "device",
}  # fmt: skip


class DQN:
    def __init__(self, policy, env, **kwargs):
        unknown = set(kwargs) - PARAMETERS
        if unknown:
            raise TypeError(f"DQN.__init__() got unexpected keyword arguments {sorted(unknown)}")
        self.env, self.seed, self.num_timesteps = env, kwargs.get("seed"), 0

    def set_logger(self, logger):
        self.logger = logger

    def learn(self, total_timesteps):
        self.env.reset(seed=self.seed)
        self.env.action_space.seed(self.seed)
        for _ in range(total_timesteps):
            _, _, terminated, truncated, _ = self.env.step(self.env.action_space.sample())
            self.num_timesteps += 1
            if terminated or truncated:
                self.env.reset()
        return self

    def predict(self, observation, deterministic=False):
        return np.zeros(len(observation), dtype=np.int64), None
