# rl-zoo3 hyperparameters of PPO, the thesis' table 5.3 (as `lookout train --preset thesis`) for the lookout presets.
# `default` serves every vector-observation preset (rl-zoo3 falls back to it); the `_maps`
# presets observe a Dict (vector + occupancy maps) and take MultiInputPolicy.
#   python -m rl_zoo3.train --algo ppo --env lookout/PatternBase-v0 --gym-packages lookout \
#       --conf-file "$(python -m lookout.zoo ppo)"
#   lookout train --algo ppo --hyperparams FILE   # without the file: --preset thesis, these values
default: &default
  n_envs: 8
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  n_steps: 4096
  batch_size: 32
  n_epochs: 20
  learning_rate: !!float 2.5e-4
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.001
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.ReLU)"
lookout/PatternBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/PatternHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/PatternDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/PositionBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/PositionHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/PositionDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/VelocityBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/VelocityHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/VelocityDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/AbsoluteBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/AbsoluteHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
lookout/AbsoluteDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
