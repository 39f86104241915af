"""RL Zoo's hyperparameters of sb3_rmp2 for PPO (``--conf-file sb3_rmp2.zoo.hyperparams.ppo``)."""

from sb3_rmp2.zoo.hyperparams import zoo_hyperparams

hyperparams = zoo_hyperparams("ppo")
