"""The declarative task model, a networkx graph.

The graph is the contract between learning and reproduction: reproduction
reads nothing else. Its schema is documented in ``docs/model-schema.md``.
Nodes are keyframe groups (``c1``, ``c2``, ...) in order; every constraint is
either a node's unary domain entry or an edge of a ``MultiDiGraph`` whose key
is the constraint's id, so that every constraint has one name that an
explanation can refer to. All attribute values are JSON types (lists, not
tuples), so a saved model loads back equal.

A :class:`TaskModel` keeps that graph as read-only records (its attributes, its
nodes, its edges in networkx's order) and builds the networkx graph only for
who asks for it (:attr:`TaskModel.graph`): reading a model file and reproducing
never import networkx, whose package loads all of its algorithms.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

from ..config import LearningConfig
from ..errors import ModelFileError
from .constraints import Constraint, ObjectConstraint, domain_kind, edge_kind
from .constraints.base import frozen, thawed
from .groups import Group

if TYPE_CHECKING:
    import networkx as nx

    from .answers import Question

__all__ = ["TaskModel", "MODEL_FORMAT"]

K = TypeVar("K", bound=Constraint)

MODEL_FORMAT = "kfsem.model/1"

#: One edge: source, target, key (the constraint's id), and its read-only attributes.
_Edge = tuple[Any, Any, Any, Mapping[str, Any]]
_ENDS = ("source", "target", "key")


def _networkx_order(edges: list[Mapping[str, Any]], rank: Mapping[str, int]) -> list:
    """The edges as a ``MultiDiGraph`` given them in this order iterates them: by source (in
    node order), then by target in the order of its first edge from that source, then as
    given."""
    first: dict[tuple[str, str], int] = {}
    for i, edge in enumerate(edges):
        first.setdefault((edge["source"], edge["target"]), i)
    return sorted(edges, key=lambda e: (rank[e["source"]], first[e["source"], e["target"]]))


class TaskModel:
    """A learned task: the graph plus read-only views of it.

    The model is immutable: it keeps its own copy of the graph it is given,
    and every accessor returns a copy or a read-only view, so that changing
    what a caller got never changes the model. Two models are equal when
    their graphs hold the same nodes, edges and attributes (what
    :func:`~kfsem_csp.save_model` writes). Build one from a file or a dict with
    :func:`~kfsem_csp.load_model` / :func:`~kfsem_csp.model_from_dict`, which
    validate it completely.
    """

    def __init__(self, graph: nx.MultiDiGraph) -> None:
        if not (graph.is_directed() and graph.is_multigraph()):
            raise ModelFileError(
                f"a task model's graph is a networkx MultiDiGraph (directed, its edges keyed "
                f"by constraint id), not a {type(graph).__name__}: build it as "
                "nx.MultiDiGraph, or read a model file with load_model")
        # frozen copies every container: the model shares nothing with the caller's graph
        self._adopt(frozen(graph.graph), {name: frozen(data) for name, data in graph.nodes(data=True)},
                    tuple((u, v, key, frozen(data))
                          for u, v, key, data in graph.edges(keys=True, data=True)))

    @classmethod
    def from_document(cls, document: Mapping[str, Any]) -> TaskModel:
        """The model of a node-link document such as :meth:`to_dict` gives, without networkx.

        The document is not validated (:func:`~kfsem_csp.model_from_dict` validates it
        first) and the model shares no mutable data with it. Nodes are taken in group
        order and edges in the order networkx keeps them, so that ``to_dict`` is the same
        after any number of saves and loads, and equal to what the graph would give.
        """
        nodes = sorted(document["nodes"], key=lambda node: node["order"])
        edges = _networkx_order(document["edges"], {n["id"]: i for i, n in enumerate(nodes)})
        model = cls.__new__(cls)
        model._adopt(frozen(document["graph"]),
                     {node["id"]: frozen({k: v for k, v in node.items() if k != "id"})
                      for node in nodes},
                     tuple((e["source"], e["target"], e["key"],
                            frozen({k: v for k, v in e.items() if k not in _ENDS}))
                           for e in edges))
        return model

    def _adopt(self, attributes: Mapping[str, Any], nodes: dict[Any, Mapping[str, Any]],
               edges: tuple[_Edge, ...]) -> None:
        self._meta, self._nodes, self._edges = attributes, nodes, edges
        # A hand-built graph's content is checked only when saved or validated: not here.
        self._order = sorted(nodes, key=lambda n: nodes[n].get("order", 0))

    @property
    def records(self) -> tuple[Mapping[str, Any], dict[Any, Mapping[str, Any]], tuple[_Edge, ...]]:
        """The graph's attributes, nodes and edges as read-only records (what a model
        derived from this one, such as one with operator rules, is built from)."""
        return self._meta, self._nodes, self._edges

    @property
    def graph(self) -> nx.MultiDiGraph:
        """The networkx graph (nodes: groups, edges keyed by constraint id), a new one at
        each call, so that changing it never changes the model."""
        import networkx as nx  # here, for who asks for the graph: nothing else needs it

        graph = nx.MultiDiGraph()
        graph.graph.update(thawed(self._meta))
        graph.add_nodes_from((name, thawed(data)) for name, data in self._nodes.items())
        graph.add_edges_from((u, v, key, thawed(data)) for u, v, key, data in self._edges)
        return graph

    @property
    def frame(self) -> str:
        """The base frame: the frame of every pose the model was learned from."""
        return self._meta["frame"]

    @property
    def tool_frame(self) -> str | None:
        """The frame whose poses the demonstrations' end-effector poses were (the frame that
        must reach each target); None when the demonstrations did not name it."""
        return self._meta.get("tool_frame")

    @property
    def attributes(self) -> dict[str, str]:
        """The attribute schema learned from: name -> "discrete" | "continuous"."""
        return dict(self._meta["attributes"])

    @property
    def demonstration_names(self) -> list[str]:
        """The names of the demonstrations the model was learned from, in file order."""
        return [d["name"] for d in self._meta.get("demonstrations", ())]

    @property
    def doubtful(self) -> dict[str, float]:
        """What chance alone could have shown, not yet answered: constraint id or situational
        group -> its chance (:mod:`kfsem_csp.learn.chance`), in model order."""
        return {entry["about"]: entry["chance"] for entry in self._meta.get("doubtful", ())}

    @property
    def answers(self) -> list[dict[str, Any]]:
        """The teacher's answers so far, oldest first, each with its provenance: what it
        settled (``about``), the question, the answer, whether the constraint was ``kept``,
        the grouping shown (a scene's question) and, for a drop, what was ``removed``."""
        return [thawed(entry) for entry in self._meta.get("answers", ())]

    def answered(self, question: Question, yes: bool) -> TaskModel:
        """The model with the teacher's answer to ``question``: its constraint kept (no longer
        doubtful) or dropped, and the answer recorded in the graph (``answers``)."""
        from .answers import answered

        return answered(self, question, yes)

    @functools.cached_property
    def config(self) -> LearningConfig:
        """The settings learned with (built once: every mask of every solve asks for them)."""
        return LearningConfig.from_stored(thawed(self._meta["config"]))

    @property
    def groups(self) -> list[str]:
        """Every group name in order (c1 first)."""
        return list(self._order)

    def group(self, name: str) -> Group:
        """A group as a frozen record (``KeyError`` for an unknown group)."""
        return self._groups[name]

    @functools.cached_property
    def _groups(self) -> dict[str, Group]:
        domains: dict[str, list[ObjectConstraint]] = {name: [] for name in self._order}
        for constraint in self._constraints:
            if isinstance(constraint, ObjectConstraint):
                domains[constraint.group].append(constraint)
        return {name: Group.from_node(name, self._nodes[name], tuple(domains[name]))
                for name in self._order}

    @property
    def keyframe_groups(self) -> list[str]:
        """Groups with a robot pose, in keyframe order (c1 excluded)."""
        return [g for g in self._order if self._nodes[g]["kind"] == "keyframe"]

    @property
    def object_groups(self) -> list[str]:
        """Groups that select a scene object (one CP-SAT variable each)."""
        return [g for g in self._order if self._nodes[g].get("frame") == "object"
                or self._nodes[g]["kind"] == "situational"]

    def one_object(self, groups: Collection[str]) -> list[set[str]]:
        """``groups`` in classes that are one object (joined by "same object" constraints
        among them), each class in the order of its first group."""
        of = {g: g for g in groups}  # union-find: each group's representative

        def root(g: str) -> str:
            while of[g] != g:
                of[g] = of[of[g]]
                g = of[g]
            return g

        for c in self.constraints():
            if c.identity == "same" and set(c.groups) <= of.keys():
                a, b = (root(g) for g in c.groups)
                of[b] = a
        classes: dict[str, set[str]] = {}
        for g in groups:
            classes.setdefault(root(g), set()).add(g)
        return list(classes.values())

    def one_per_object(self, groups: Sequence[str]) -> list[str]:
        """The first group of each class of :meth:`one_object`, in the order of ``groups``."""
        firsts = {min(c, key=groups.index) for c in self.one_object(groups)}
        return [g for g in groups if g in firsts]

    @functools.cached_property
    def _constraints(self) -> tuple[Constraint, ...]:
        return tuple(self._all_constraints())

    def _all_constraints(self) -> Iterator[Constraint]:
        for name in self._order:
            for attribute, entry in self._nodes[name].get("unary", {}).items():
                kind = self._kind(domain_kind, entry.get("kind"), f"unary:{name}:{attribute}")
                yield kind.from_json((name,), {"attribute": attribute, **entry})
        for u, v, key, data in self._edges:
            yield self._kind(edge_kind, data.get("kind"), key).from_json((u, v), data)

    @staticmethod
    def _kind(find: Callable[[str], type[K]], tag: Any, where: str) -> type[K]:
        try:
            return find(tag)
        except (KeyError, TypeError):
            raise ModelFileError(
                f"constraint '{where}' has kind {tag!r}, which no registered constraint kind "
                "has; register the kind (kfsem_csp.model.constraints.register) or fix the "
                "model") from None

    def constraints(self) -> Iterator[Constraint]:
        """Every constraint: unary ones in group order, then edges in file order."""
        return iter(self._constraints)

    def constraint(self, constraint_id: str) -> Constraint:
        for constraint in self._constraints:
            if constraint.id == constraint_id:
                return constraint
        raise KeyError(constraint_id)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document :func:`~kfsem_csp.save_model` writes: networkx's node-link
        form of :attr:`graph`, its nodes in group order."""
        import networkx as nx  # saving is learning's business: reproducing never saves

        data = nx.node_link_data(self.graph, edges="edges")
        data["nodes"].sort(key=lambda node: node["order"])
        return {"format": MODEL_FORMAT, **data}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TaskModel):
            return NotImplemented
        return self._records() == other._records()

    def _records(self) -> tuple[Any, Any, list[Any]]:
        """What the document is made of, as plain JSON (comparing needs no networkx)."""
        return (thawed(self._meta), thawed(self._nodes),
                [[u, v, key, thawed(data)] for u, v, key, data in self._edges])

    def __repr__(self) -> str:
        return (f"TaskModel(groups={self.groups}, "
                f"constraints={sum(1 for _ in self.constraints())})")
