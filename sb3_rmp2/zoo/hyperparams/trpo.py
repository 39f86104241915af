"""RL Zoo's hyperparameters of sb3_rmp2 for TRPO (``--conf-file sb3_rmp2.zoo.hyperparams.trpo``)."""

from sb3_rmp2.zoo.hyperparams import zoo_hyperparams

hyperparams = zoo_hyperparams("trpo")
