"""``python -m agents.training``: ``train.py``'s command line (:mod:`agents.training.cli`), for
a process that has the installed package but not the repository's ``train.py``."""

from agents.training.cli import run

if __name__ == "__main__":
    run()
