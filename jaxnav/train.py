"""``python -m jaxnav.train``: the DQN trainer (issue 5). Not built yet."""

import sys


def main(argv=None) -> int:
    print("jaxnav.train: the DQN trainer is not built yet (see the trainer issue); "
          "the foundation, guidance and control, and the batched environment (jaxnav.env) are available as a library.",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
