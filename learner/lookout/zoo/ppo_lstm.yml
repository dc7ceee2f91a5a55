# rl-zoo3 hyperparameters of RecurrentPPO (sb3-contrib): an LSTM over the thesis' observations for the lookout presets.
# `default` serves every vector-observation preset (rl-zoo3 falls back to it); the `_maps`
# presets observe a Dict (vector + occupancy maps) and take MultiInputLstmPolicy.
#   python -m rl_zoo3.train --algo ppo_lstm --env lookout/PatternBase-v0 --gym-packages lookout \
#       --conf-file "$(python -m lookout.zoo ppo_lstm)"
#   lookout train --algo ppo_lstm                 # this file is lookout train's default for ppo_lstm
default: &default
  n_envs: 8
  n_timesteps: !!float 5e6
  policy: MlpLstmPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.001
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.ReLU)"
lookout/PatternBaseMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/PatternHistoryMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/PatternDemoMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/PositionBaseMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/PositionHistoryMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/PositionDemoMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/VelocityBaseMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/VelocityHistoryMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/VelocityDemoMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/AbsoluteBaseMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/AbsoluteHistoryMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
lookout/AbsoluteDemoMaps-v0:
  <<: *default
  policy: MultiInputLstmPolicy
