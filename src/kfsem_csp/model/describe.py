"""Words for task models and their constraints, shared by the CLI and explanations."""

from __future__ import annotations

from ..model.task_model import Constraint, TaskModel

__all__ = ["describe_constraint", "describe_domain", "describe_group", "model_summary", "number"]


def number(value: float) -> str:
    """A number for people: four significant digits."""
    return f"{round(value, 9) + 0.0:.4g}"  # no 1e-17 residue, no "-0"


def describe_domain(attribute: str, entry: dict) -> str:
    """``shape = cube`` or ``size in [0.035, 0.045]``."""
    if entry["kind"] == "discrete":
        return f"{attribute} = {entry['value']}"
    return f"{attribute} in [{number(entry['low'])}, {number(entry['high'])}]"


def describe_constraint(constraint: Constraint) -> str:
    """One sentence stating what a constraint demands of a scene."""
    data, groups = constraint.data, constraint.groups
    if constraint.kind == "unary":
        if data["kind"] == "discrete":
            return f"{groups[0]} must have {data['attribute']} {data['value']!r}"
        return (f"{groups[0]} must have {data['attribute']} between {number(data['low'])} "
                f"and {number(data['high'])}")
    a, b = groups
    if constraint.kind == "equal":
        return f"{a} and {b} must have the same {data['attribute']}"
    if constraint.kind == "linear":
        sign = "+" if data["intercept"] >= 0 else "-"
        return (f"{b}'s {data['attribute']} must be {number(data['slope'])} x {a}'s "
                f"{sign} {number(abs(data['intercept']))} (within {number(data['tolerance'])})")
    if constraint.kind == "relation":
        return {"on": f"{a} must be on or in {b}", "next_to": f"{a} must be next to {b}",
                "has": f"{b} must be on or in {a}"}[data["relation"]]
    if constraint.kind == "same_object":
        return f"{a} and {b} must be the same object"
    return f"{a} and {b} must be different objects"


def describe_group(model: TaskModel, name: str) -> str:
    """A line naming what a group is and the domain it selects from."""
    node = model.group(name)
    if node["kind"] == "initial":
        return f"{name}: the scene before the demonstration"
    domain = ", ".join(describe_domain(a, e) for a, e in node.get("unary", {}).items())
    if node["kind"] == "situational":
        role = {"on": f"what {node['anchor']} stands on or in",
                "next_to": f"what stands next to {node['anchor']}",
                "has": f"what stands on or in {node['anchor']}"}[node["relation"]]
        return f"{name}: situational, {role} {{{domain}}}"
    if node["frame"] == "base":
        return f"{name}: {node['action']} in the robot base frame (gripper {node['gripper']})"
    return f"{name}: {node['action']} (gripper {node['gripper']}) {{{domain or 'any object'}}}"


def model_summary(model: TaskModel) -> str:
    """A readable summary: groups with their domains, then the constraints between them."""
    lines = ["Groups:"]
    lines += [f"  {describe_group(model, g)}" for g in model.groups]
    between = [c for c in model.constraints() if c.kind not in ("unary", "distinct_object")]
    lines.append("Constraints between groups:")
    lines += [f"  {describe_constraint(c)}" for c in between] or ["  none"]
    distinct = [c.groups for c in model.constraints() if c.kind == "distinct_object"]
    if distinct:
        lines.append(f"  {len(distinct)} pairs of groups must be different objects")
    return "\n".join(lines)
