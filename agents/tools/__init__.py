"""Research tools, each a command (``python -m agents.tools.<name> --help``), not library code:

- :mod:`~agents.tools.curves`: learning curves of training runs;
- :mod:`~agents.tools.push_trace`: one push traced step by step (top view, DCM error);
- :mod:`~agents.tools.push_screen`: a quick survival count near the fall boundary;
- :mod:`~agents.tools.selection`: the checkpoint selection rule on a validation report;
- :mod:`~agents.tools.ship`: one checkpoint of a run copied into a small directory to ship.
"""
