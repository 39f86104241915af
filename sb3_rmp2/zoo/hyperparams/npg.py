"""RL Zoo's hyperparameters of sb3_rmp2 for NPG (``--conf-file sb3_rmp2.zoo.hyperparams.npg``)."""

from sb3_rmp2.zoo.hyperparams import zoo_hyperparams

hyperparams = zoo_hyperparams("npg")
