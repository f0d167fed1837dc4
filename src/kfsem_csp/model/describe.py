"""Words for task models: a line per group and a readable summary, shared by the CLI."""

from __future__ import annotations

from .constraints import PairConstraint
from .task_model import TaskModel

__all__ = ["describe_group", "model_summary"]


def describe_group(model: TaskModel, name: str) -> str:
    """A line naming what a group is and the domain it selects from."""
    group = model.group(name)
    if group.role == "initial":
        return f"{name}: the scene before the demonstration"
    domain = ", ".join(c.domain_text() for c in group.domains)
    if group.role == "situational":
        role = {"on": f"what {group.anchor} stands on or in",
                "next_to": f"what stands next to {group.anchor}",
                "has": f"what stands on or in {group.anchor}"}[group.relation or ""]
        return f"{name}: situational, {role} {{{domain}}}"
    if group.frame == "base":
        return f"{name}: {group.action} in the robot base frame (gripper {group.gripper})"
    return f"{name}: {group.action} (gripper {group.gripper}) {{{domain or 'any object'}}}"


#: The kinds, by tag, a summary counts in one line instead of listing each.
COUNTED = frozenset({"distinct_object"})


def model_summary(model: TaskModel) -> str:
    """A readable summary: groups with their domains, then the constraints between them."""
    lines = ["Groups:"]
    lines += [f"  {describe_group(model, g)}" for g in model.groups]
    pairs = [c for c in model.constraints() if isinstance(c, PairConstraint)]
    lines.append("Constraints between groups:")
    lines += [f"  {c.sentence()}" for c in pairs if c.tag not in COUNTED] or ["  none"]
    counted: dict[type[PairConstraint], int] = {}
    for c in pairs:
        if c.tag in COUNTED:
            counted[type(c)] = counted.get(type(c), 0) + 1
    lines += [f"  {kind.count_line(count)}" for kind, count in counted.items()]
    return "\n".join(lines)
