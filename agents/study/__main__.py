"""``python -m agents.study STUDY.yml``: :mod:`agents.study.cli`."""

from agents.study.cli import main

if __name__ == "__main__":
    main()
