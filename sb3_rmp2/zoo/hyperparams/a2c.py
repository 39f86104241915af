"""RL Zoo's hyperparameters of sb3_rmp2 for A2C (``--conf-file sb3_rmp2.zoo.hyperparams.a2c``)."""

from sb3_rmp2.zoo.hyperparams import zoo_hyperparams

hyperparams = zoo_hyperparams("a2c")
