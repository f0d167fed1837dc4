"""The teacher's answers: a model that keeps or drops a doubtful constraint, and says so.

Learning records, in the graph's ``doubtful`` list, every constraint (or situational group)
that chance alone would have shown with some probability (:mod:`kfsem_csp.learn.chance`).
A :class:`Question` asks about one of them; :func:`answered` returns the model with it kept
(no longer doubtful) or dropped, and appends the answer to the graph's ``answers`` list with
its provenance: the question's words, the answer, the grouping shown (a scene's question)
and, for a drop, everything removed, so that the learned model can be read back from the
file. Dropping a situational group removes its node, its domains and its edges; its name is
then missing from c1, c2, ... (the model file allows that gap for a group an answer removed).
An equality chain is one question: all its links go together.

:func:`without` gives the same removal unrecorded: the asking stage's plausible readings.
Nothing here imports networkx or ortools.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from ..errors import KfsemError
from .constraints.base import thawed
from .constraints.registry import edge_kind

if TYPE_CHECKING:
    from .task_model import TaskModel

__all__ = ["Question", "answered", "without", "document_of"]


@dataclass(frozen=True)
class Question:
    """A yes/no question to the teacher about one doubtful constraint.

    Attributes
    ----------
    about
        What it settles: a constraint id (``unary:c3:color``) or a situational group's name
        (``c7``), as the model's ``doubtful`` list names it.
    sentence
        The question in words, answerable with yes or no.
    chance
        How likely chance alone would have shown what the demonstrations showed.
    impact
        How many groupings the answer changes: on the demonstrations' own scenes (a
        question from the demonstrations), or on the scene asked about.
    grouping
        A scene's question: the grouping shown (group -> object id), which the learned
        model rejects only because of ``about`` (and ``also``). Answering yes ("it would
        also do") drops them; no keeps ``about`` when it alone refuses the grouping. Empty
        for a question about the constraint itself, where yes keeps it ("it must") and no
        drops it ("it was chance").
    also
        A scene's question about a grouping several doubts refuse: the others. A yes drops
        them all (an intended grouping shows each was chance); a no settles none of them
        (one of them at least matters, which one the grouping cannot tell), so they stay
        doubtful; recorded, it keeps a scene from showing a grouping that needs them all
        dropped again.
    """

    about: str
    sentence: str
    chance: float
    impact: int = 0
    grouping: Mapping[str, str] = field(default_factory=dict)
    also: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "grouping", MappingProxyType(dict(self.grouping)))
        object.__setattr__(self, "also", tuple(self.also))

    @property
    def abouts(self) -> tuple[str, ...]:
        """Everything the question is about: ``about`` and ``also``."""
        return (self.about, *self.also)

    @property
    def identity(self) -> tuple[tuple[str, ...], tuple[tuple[str, str], ...]]:
        """What makes a question the same one when asked again: its doubts and the grouping
        it shows (its words and ranking may change as others are answered)."""
        return self.abouts, tuple(self.grouping.items())

    def keeps(self, yes: bool) -> bool:
        """Whether answering ``yes`` keeps the constraint (all of them, for ``also``)."""
        return yes if not self.grouping else not yes

    def settles(self, yes: bool) -> bool:
        """Whether answering ``yes`` settles what the question is about (a no to a grouping
        several doubts refuse settles none of them)."""
        return not (self.also and not yes)

    def to_dict(self) -> dict[str, Any]:
        entry: dict[str, Any] = {"about": self.about, "question": self.sentence,
                                 "chance": self.chance, "impact": self.impact}
        if self.grouping:
            entry["grouping"] = dict(self.grouping)
        if self.also:
            entry["also"] = list(self.also)
        return entry


def document_of(model: TaskModel) -> dict[str, Any]:
    """The model's node-link document (as :meth:`TaskModel.to_dict` gives it, without
    networkx): what a changed model is rebuilt from."""
    from .task_model import MODEL_FORMAT

    meta, nodes, edges = model.records
    return {"format": MODEL_FORMAT, "directed": True, "multigraph": True,
            "graph": thawed(meta),
            "nodes": [{"id": name, **thawed(data)} for name, data in nodes.items()],
            "edges": [{"source": u, "target": v, "key": key, **thawed(data)}
                      for u, v, key, data in edges]}


def _unknown(model: TaskModel, about: str) -> KfsemError:
    doubtful = ", ".join(model.doubtful) or "none"
    return KfsemError(f"the model has no constraint or situational group {about!r} to keep or "
                      f"drop; its doubtful ones are: {doubtful}. Ask kfsem_csp.questions(model) "
                      "for the questions this model can answer")


def _remove(document: dict[str, Any], model: TaskModel, about: str) -> dict[str, list]:
    """Take ``about`` out of the document; returns what was removed."""
    removed: dict[str, list] = {}
    if about in model.groups:
        if model.group(about).role != "situational":
            raise KfsemError(f"group {about!r} is a keyframe group: only a situational group "
                             "(an object no keyframe moves) can be dropped")
        removed["nodes"] = [n for n in document["nodes"] if n["id"] == about]
        document["nodes"] = [n for n in document["nodes"] if n["id"] != about]
        gone = [e for e in document["edges"] if about in (e["source"], e["target"])]
        relinked = _close_chains(document, about, gone)
        if relinked:
            removed["relinked"] = relinked
    else:
        try:
            constraint = model.constraint(about)
        except KeyError:
            raise _unknown(model, about) from None
        if constraint.kind == "unary":
            node = next(n for n in document["nodes"] if n["id"] == constraint.groups[0])
            attribute = about.split(":", 2)[2]
            removed["unary"] = [{"group": node["id"], "attribute": attribute,
                                 "entry": node["unary"].pop(attribute)}]
            return removed
        edge = next(e for e in document["edges"] if e["key"] == about)
        chain = edge.get("chain")
        gone = [e for e in document["edges"] if e["key"] == about or (
            chain is not None and e.get("chain") == chain
            and e.get("attribute") == edge.get("attribute") and e["kind"] == edge["kind"])]
    removed["edges"] = gone
    at = min((i for i, e in enumerate(document["edges"]) if e in gone), default=0)
    kept = [e for e in document["edges"] if e not in gone]
    document["edges"] = [*kept[:at], *removed.get("relinked", ()), *kept[at:]]
    return removed


def _close_chains(document: dict[str, Any], group: str, gone: list[dict]) -> list[dict]:
    """Take every equality chain through ``group`` out with it (adding its links to
    ``gone``) and close it up around the group: the links of the chain without it, in
    place of the old ones (c2 = c5 = c6 without c5 is c2 = c6). Returns the new links."""
    relinked: list[dict] = []
    chains = {(e["kind"], e["attribute"], tuple(e["chain"])) for e in document["edges"]
              if group in e.get("chain", ())}
    for kind, attribute, chain in sorted(chains):
        links = [e for e in document["edges"] if e["kind"] == kind
                 and e.get("attribute") == attribute and tuple(e.get("chain", ())) == chain]
        gone.extend(e for e in links if e not in gone)
        rest = [g for g in chain if g != group]
        relinked.extend({**links[0], "source": a, "target": b, "chain": rest,
                         "key": _link_key(links[0], a, b)} for a, b in zip(rest, rest[1:]))
    return relinked


def _link_key(edge: Mapping[str, Any], source: str, target: str) -> str:
    """The key of ``edge``'s kind between other groups (as the model file demands it)."""
    return edge_kind(edge["kind"]).json_key(source, target, edge)


def _first_links(removed: Mapping[str, list], document: Mapping[str, Any]) -> dict[str, str]:
    """Old first-link key -> new, for the chains a dropped group closed up (a chain's doubt
    is named by its first link)."""
    present = {n["id"] for n in document["nodes"]}
    renamed = {}
    for edge in removed.get("edges", ()):
        chain = edge.get("chain")
        if not chain or [edge["source"], edge["target"]] != list(chain[:2]):
            continue
        rest = [g for g in chain if g in present]
        if 2 <= len(rest) < len(chain):
            renamed[edge["key"]] = _link_key(edge, rest[0], rest[1])
    return renamed


def _doubts_left(graph: dict[str, Any], document: dict[str, Any], removed: dict[str, list],
                 settled: Collection[str]) -> None:
    """The graph's doubtful list after a removal: settled ones and those removed gone, a
    closed-up chain's doubt named by its new first link."""
    renamed = _first_links(removed, document)
    doubtful = [{**d, "about": renamed.get(d["about"], d["about"])}
                for d in graph.get("doubtful", ()) if d["about"] not in settled]
    graph["doubtful"] = [d for d in doubtful if _still_there(document, d["about"])]
    if not graph["doubtful"]:
        del graph["doubtful"]


def _still_there(document: dict[str, Any], about: str) -> bool:
    if any(n["id"] == about for n in document["nodes"]):
        return True
    if any(e["key"] == about for e in document["edges"]):
        return True
    return any(f"unary:{n['id']}:{attribute}" == about
               for n in document["nodes"] for attribute in n.get("unary", {}))


def _rebuilt(document: dict[str, Any]) -> TaskModel:
    from ..io.model_file import model_from_dict  # the whole document checked again

    return model_from_dict(document, source="the answered model")


def without(model: TaskModel, abouts: Collection[str]) -> TaskModel:
    """The model with these doubtful constraints or situational groups dropped, unrecorded
    (a reading of the demonstrations in which they were chance)."""
    document = document_of(model)
    removals = [_remove(document, model, about) for about in abouts
                if _still_there(document, about)]
    _doubts_left(document["graph"], document, _merged(removals), abouts)
    # not checked again: only whole constraints left a valid model (a reading is never saved)
    from .task_model import TaskModel

    return TaskModel.from_document(document)


def _merged(removals: list[dict[str, list]]) -> dict[str, list]:
    merged: dict[str, list] = {}
    for removed in removals:
        for part, entries in removed.items():
            merged.setdefault(part, []).extend(entries)
    return merged


def answered(model: TaskModel, question: Question, yes: bool) -> TaskModel:
    """The model after the teacher answered ``question``: ``about`` (and ``also``) kept
    (and no longer doubtful, when the answer settles it) or dropped, the answer appended
    to the graph's ``answers``."""
    for about in question.abouts:
        if about not in model.doubtful:
            raise _unknown(model, about)
    if question.also and not question.grouping:
        raise KfsemError("a question about several doubts must show the grouping they refuse "
                         "(Question.grouping): only a scene's question asks about several")
    document = document_of(model)
    keep = question.keeps(yes)
    record: dict[str, Any] = {"about": question.about, "question": question.sentence,
                              "answer": "yes" if yes else "no", "kept": keep,
                              "chance": question.chance}
    if question.also:
        record["also"] = list(question.also)
    if question.grouping:
        record["grouping"] = dict(question.grouping)
    if not keep:
        record["removed"] = _merged([_remove(document, model, about)
                                     for about in question.abouts
                                     if _still_there(document, about)])
    graph = document["graph"]
    _doubts_left(graph, document, record.get("removed", {}),
                 question.abouts if question.settles(yes) else ())
    graph["answers"] = [*graph.get("answers", ()), record]
    return _rebuilt(document)
