"""``python -m sb3_rmp2.zoo train|enjoy [RL Zoo options]``: RL Zoo with sb3_rmp2's algorithms,
hyperparameters and samplers (see :mod:`sb3_rmp2.zoo`); ``hyperparams --algo A`` prints A's
hyperparameters as a YAML file to start your own from.

    python -m sb3_rmp2.zoo train --algo npg --env sb3_rmp2/PointReach-v0 -f logs
    python -m sb3_rmp2.zoo enjoy --algo npg --env sb3_rmp2/PointReach-v0 -f logs --no-render -n 300
    python -m sb3_rmp2.zoo train --algo ppo --env sb3_rmp2/PointReach-v0 --optimize --n-trials 20 \\
        --storage logs/study.log --study-name ppo-point   # other machines: the same command
    python -m rl_zoo3.plots.plot_train -a npg -e PointReach-v0 -f logs
    python -m sb3_rmp2.zoo hyperparams --algo npg > mine.yml   # then: train ... -conf mine.yml
"""

from __future__ import annotations

import sys

from sb3_rmp2.zoo import hyperparams_module, register_with_zoo

COMMANDS = ("train", "enjoy", "hyperparams")
CONF_OPTIONS = ("-conf", "--conf-file")


def algorithm_of(argv: list[str]) -> str:
    """The ``--algo`` of ``argv``; the zoo's default, ``ppo``, if none."""
    algorithm = "ppo"
    for index, token in enumerate(argv):
        if token == "--algo" and index + 1 < len(argv):
            algorithm = argv[index + 1]
        elif token.startswith("--algo="):
            algorithm = token.split("=", 1)[1]
    return algorithm


def with_default_conf_file(argv: list[str]) -> list[str]:
    """``argv`` with ``--conf-file`` set to sb3_rmp2's hyperparameters of its ``--algo`` unless one is given."""
    if any(token.split("=")[0] in CONF_OPTIONS for token in argv):
        return argv
    module = hyperparams_module(algorithm_of(argv))
    return argv if module is None else [*argv, "--conf-file", module]


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in COMMANDS:
        raise SystemExit(f"usage: python -m sb3_rmp2.zoo {{{','.join(COMMANDS)}}} [RL Zoo options]\n\n{__doc__}")
    command, rest = argv[0], argv[1:]
    if command == "hyperparams":
        from sb3_rmp2.zoo.hyperparams import hyperparams_yaml

        try:
            print(hyperparams_yaml(algorithm_of(rest)), end="")
        except ValueError as error:
            raise SystemExit(f"--algo: {error}") from None
        return
    register_with_zoo()
    if command == "train":
        import rl_zoo3.train

        from sb3_rmp2.zoo.experiment_manager import RMP2ExperimentManager

        rl_zoo3.train.ExperimentManager = RMP2ExperimentManager  # the zoo's train() builds this class
        entry, rest = rl_zoo3.train.train, with_default_conf_file(rest)
    else:
        import rl_zoo3.enjoy

        entry = rl_zoo3.enjoy.enjoy
    sys.argv = [f"sb3_rmp2.zoo {command}", *rest]  # the zoo parses sys.argv
    entry()


if __name__ == "__main__":
    main()
