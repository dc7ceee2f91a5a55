"""What a ``lookout eval`` result file says about itself, for the commands that read one
(``lookout report``, ``lookout experiment``) as well as the one that writes it
(:mod:`lookout.commands.evaluate`): its format and how its model chose the actions."""

from __future__ import annotations

#: ``format`` of an eval file (2: it names its metrics, :mod:`lookout.commands.metrics`).
EVAL_FORMAT = "lookout.eval/2"
#: ``policy.actions`` of a model played by its action mean (``deterministic=True``; also what an
#: eval file without the key means).
MEAN_ACTIONS = "mean"
#: ``policy.actions`` of a model played by actions sampled from its policy's distribution.
SAMPLED_ACTIONS = "sampled"
#: The action modes a model can be evaluated in, in the order commands take them by default.
ACTION_MODES = (MEAN_ACTIONS, SAMPLED_ACTIONS)


def policy_actions(policy: dict) -> str | None:
    """How an eval file's model chose its actions (:data:`MEAN_ACTIONS` when the file predates
    the key); None for a baseline."""
    if policy.get("kind") == "baseline":
        return None
    return policy.get("actions", MEAN_ACTIONS)


def action_modes_problem(modes: object) -> str | None:
    """Why ``modes`` is not a list of action modes to evaluate a model in (None when it is): one
    or more of :data:`ACTION_MODES`, each once."""
    if not isinstance(modes, list) or not modes:
        return f"must be a non-empty list of {' and '.join(map(repr, ACTION_MODES))}, got {modes!r}"
    unknown = [m for m in modes if m not in ACTION_MODES]
    if unknown:
        return f"has {', '.join(map(repr, unknown))}: the action modes are {' and '.join(map(repr, ACTION_MODES))}"
    if len(set(modes)) != len(modes):
        return f"names a mode twice: {modes!r}"
    return None
