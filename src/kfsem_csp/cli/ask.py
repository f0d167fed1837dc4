"""``kfsem ask``: the teacher answers the model's questions in the terminal, or from a file.

Questions are asked one at a time and ranked again after each answer
(:func:`kfsem_csp.questions`): with ``--demonstrations``, those whose answer changes the
groupings of the demonstrations' scenes (``--every-question``: every doubt); with
``--scene``, "Would this grouping also do?"; with neither, every doubt, likeliest chance
first. ``y`` / ``n`` / ``s`` (skip) / ``q`` (stop); the end of standard input stops too.
``--answers FILE`` answers from a JSON object ``{about: "yes" | "no"}`` instead, for scripts.
The refined model is written to ``-o`` (never over an input, nor over an existing file
without ``--force``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from ..asking import questions
from ..errors import KfsemError
from ..io.inputs import load_demonstrations, load_scene
from ..io.model_file import load_model, save_model
from ..model.answers import Question
from ..model.task_model import TaskModel
from .console import EXIT_OK, _reader_may_close
from .files import _check_output, _demonstrations_text, _mapping_file, _model_text, _read, _scene_text

__all__ = ["_ask"]

_REPLIES = {"y": True, "yes": True, "n": False, "no": False}


def _asker(args: argparse.Namespace, model: TaskModel) -> Callable[[TaskModel], list[Question]]:
    if args.demonstrations is not None and args.scene is not None:
        raise KfsemError("kfsem ask asks about the demonstrations or about a scene: give "
                         "--demonstrations or --scene, not both")
    if args.demonstrations is not None:
        demos = _read(args.demonstrations, load_demonstrations, _demonstrations_text)
        if demos.frame != model.frame:
            raise KfsemError(f"the demonstrations '{args.demonstrations}' are in frame "
                             f"'{demos.frame}', the model in '{model.frame}': give the "
                             "demonstrations the model was learned from")
        return lambda m: [q for q in questions(m, demos) if args.every_question or q.impact > 0]
    if args.scene is not None:
        scene = _read(args.scene, load_scene, _scene_text)
        return lambda m: questions(m, scene=scene)
    return lambda m: questions(m)


def _file_answers(path: str, model: TaskModel) -> dict[str, bool]:
    answers = _mapping_file(path, "answers")
    found = {}
    for about, answer in answers.items():
        if answer not in ("yes", "no"):
            raise KfsemError(f"answers file '{path}': the answer for {about!r} is {answer!r}; "
                             "give \"yes\" or \"no\"")
        if about not in model.doubtful:
            raise KfsemError(f"answers file '{path}': the model has no open question about "
                             f"{about!r}; its doubts are: {', '.join(model.doubtful) or 'none'}")
        found[about] = answer == "yes"
    return found


def _reply(question: Question, number: int) -> bool | None | str:
    """The teacher's reply from standard input: True, False, None (skip) or "stop"."""
    print(f"[{number}] {question.sentence}")
    while True:
        print("    yes / no / skip / quit? ", end="", flush=True)
        line = sys.stdin.readline()
        if not line:
            print()
            return "stop"
        word = line.strip().lower()
        if word in _REPLIES:
            return _REPLIES[word]
        if word in ("s", "skip"):
            return None
        if word in ("q", "quit"):
            return "stop"
        print("    please answer y, n, s or q")


def _ask(args: argparse.Namespace) -> int:
    _check_output(args.output, [args.model, args.demonstrations, args.scene, args.answers],
                  args.force)
    model = _read(args.model, load_model, _model_text)
    asked = _asker(args, model)
    scripted = None if args.answers is None else _file_answers(args.answers, model)
    settled: set[tuple] = set()  # identities answered or skipped: not asked again
    kept = dropped = skipped = 0
    with _reader_may_close():
        while True:
            pending = [q for q in asked(model) if q.identity not in settled]
            if scripted is not None:
                pending = [q for q in pending if q.about in scripted]
            if not pending:
                break
            question = pending[0]
            settled.add(question.identity)
            reply = (scripted[question.about] if scripted is not None
                     else _reply(question, len(settled)))
            if reply == "stop":
                break
            if reply is None:
                skipped += 1
                continue
            model = model.answered(question, bool(reply))
            kept, dropped = (kept + 1, dropped) if question.keeps(bool(reply)) \
                else (kept, dropped + 1)
        save_model(model, args.output)
        print(f"{kept + dropped} answered ({kept} kept, {dropped} dropped), {skipped} "
              f"skipped, {len(model.doubtful)} still doubtful; model written to {args.output}")
    return EXIT_OK
