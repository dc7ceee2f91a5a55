# rl-zoo3 hyperparameters of SAC for the lookout presets.
# `default` serves every vector-observation preset (rl-zoo3 falls back to it); the `_maps`
# presets observe a Dict (vector + occupancy maps) and take MultiInputPolicy and a
# smaller replay buffer (each map is 2 x rows x cols bytes, stored twice per transition).
#   python -m rl_zoo3.train --algo sac --env lookout/PatternBase-v0 --gym-packages lookout \
#       --conf-file "$(python -m lookout.zoo sac)"
#   lookout train --algo sac                 # this file is lookout train's default for sac
default: &default
  n_envs: 4
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  buffer_size: 300000
  learning_starts: 10000
  batch_size: 256
  learning_rate: !!float 3e-4
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"
lookout/PatternBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/PatternHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/PatternDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/PositionBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/PositionHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/PositionDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/VelocityBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/VelocityHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/VelocityDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/AbsoluteBaseMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/AbsoluteHistoryMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
lookout/AbsoluteDemoMaps-v0:
  <<: *default
  policy: MultiInputPolicy
  buffer_size: 50000
