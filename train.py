"""``python train.py``: the sb3_rmp2 command line (the same as the installed ``sb3-rmp2``).

See ``python train.py --help`` and docs/training.md; the code is in :mod:`sb3_rmp2.cli`.
"""

from sb3_rmp2.cli import main

if __name__ == "__main__":
    main()
