"""What a ``lookout eval`` result file says about itself, for the commands that read one
(``lookout report``, ``lookout experiment``) as well as the one that writes it
(:mod:`lookout.commands.evaluate`): its format and how its model chose the actions."""

from __future__ import annotations

#: ``format`` of an eval file.
EVAL_FORMAT = "lookout.eval/1"
#: ``policy.actions`` of a model played by its action mean (``deterministic=True``; also what an
#: eval file without the key means).
MEAN_ACTIONS = "mean"
#: ``policy.actions`` of a model played by actions sampled from its policy's distribution.
SAMPLED_ACTIONS = "sampled"


def policy_actions(policy: dict) -> str | None:
    """How an eval file's model chose its actions (:data:`MEAN_ACTIONS` when the file predates
    the key); None for a baseline."""
    if policy.get("kind") == "baseline":
        return None
    return policy.get("actions", MEAN_ACTIONS)
