"""User-defined predicates: how low-level readings become relational facts (section 3.1).

A *frame* is a mapping of named low-level readings (``{"gripper": array, "object": array}``). A
:class:`Predicate` turns a frame into the ground atoms that hold in it. Predicates may take
variables: ``dist(Axis, Qual)`` yields one atom per axis. Defining a task's predicates takes a
few lines:

>>> @predicate("near", "Thing")
... def near(frame):
...     return [(name,) for name, d in frame["distances"].items() if d < 1.0]
>>> @predicate("holding")
... def holding(frame):
...     return frame["holding"]
>>> preds = PredicateSet([near, holding])
>>> str(preds.rstate({"distances": {"cup": 0.5, "door": 3.0}, "holding": True}))
'holding ∧ near(cup)'
"""

from __future__ import annotations

import reprlib
import sysconfig
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from teachrl.core.relational import Atom, RState

Frame = Mapping[str, Any]
"""Named low-level readings of one time step (sensors, actuator state, timestamp)."""


class TaskDefinitionError(TypeError):
    """A user's task gave the core something it cannot use (the message names the method or
    predicate, what it returned and what it should): input, reported in one line."""


_LIBRARIES = tuple(
    {sysconfig.get_paths()[key] for key in ("stdlib", "platstdlib", "purelib", "platlib")}
)
"""Where Python's own and installed packages' code lies (teachrl's own too, when installed)."""


def task_code_failed(what: str, error: BaseException) -> TaskDefinitionError:
    """A user's task code that raised (``what``: "predicate side(S)", "task t's demonstrate"),
    as one line naming it, the error, and the file and line it was raised at, so the person who
    wrote it can find it without a traceback."""
    where, tb = "", error.__traceback__
    while tb is not None:  # the innermost line of the user's code, not of a library it called
        name = tb.tb_frame.f_code.co_filename
        if not where or not name.startswith(_LIBRARIES):
            where = f" at {Path(name).name}:{tb.tb_lineno}"
        tb = tb.tb_next
    return TaskDefinitionError(
        f"{what} raised {type(error).__name__}: {error}{where}; fix it, then run again"
    )


class PredicateError(TaskDefinitionError):
    """A predicate's function returned something that is no binding (a user's task's mistake:
    the message names the predicate, what it returned and what it should)."""


Bindings = bool | Iterable[tuple[str, ...]]
"""What a predicate's function returns: True/False for a proposition, else argument tuples."""


@dataclass(frozen=True)
class Predicate:
    """A state predicate: a name, its variables, and the function that grounds it on a frame.

    Attributes:
        name: predicate name, e.g. ``dist``.
        params: variable names, e.g. ``("Axis", "Qual")``; empty for a proposition.
        ground: frame -> bindings. A proposition returns a bool; a predicate with variables
            returns the tuples of constants for which it holds.
    """

    name: str
    params: tuple[str, ...]
    ground: Callable[[Frame], Bindings]

    def atoms(self, frame: Frame) -> list[Atom]:
        """The ground atoms of this predicate that hold in ``frame``."""
        try:
            result = self.ground(frame)
        except Exception as error:  # a user's predicate's own bug: where it is, in one line
            raise task_code_failed(f"predicate {self}", error) from error
        if isinstance(result, bool | np.bool_):  # numpy's, as `distance < 1.5` gives
            if self.params:
                self._refuse(result, "a bool, but it has variables")
            return [Atom(self.name)] if result else []
        if isinstance(result, str | bytes) or not isinstance(result, Iterable):
            self._refuse(result, "no list of argument tuples")
        atoms = []
        for args in result:
            if isinstance(args, str | bytes) or not isinstance(args, Sequence | np.ndarray):
                # ("left",) alone: one tuple where a list of them belongs; say what came back.
                self._refuse(result, f"it holds {args!r}, which is no tuple of arguments")
            if len(args) != len(self.params):
                self._refuse(args, f"{len(args)} arguments, not {len(self.params)}")
            atoms.append(Atom(self.name, tuple(str(a) for a in args)))
        return atoms

    def _refuse(self, got: object, what: str) -> NoReturn:
        example = (
            "True or False" if not self.params else f"[({', '.join(['...'] * len(self.params))},)]"
        )
        shown = reprlib.repr(got)  # a long list would fill the terminal
        raise PredicateError(f"predicate {self} returned {shown}: {what}; return {example}")

    def __str__(self) -> str:
        return f"{self.name}({', '.join(self.params)})" if self.params else self.name


def predicate(name: str, *params: str) -> Callable[[Callable[[Frame], Bindings]], Predicate]:
    """Decorator that makes a :class:`Predicate` from a grounding function."""

    def wrap(fn: Callable[[Frame], Bindings]) -> Predicate:
        return Predicate(name, tuple(params), fn)

    return wrap


class PredicateSet:
    """The state predicates of a task: turns frames into r-states (Algorithm 1's inner step)."""

    def __init__(self, predicates: Sequence[Predicate]) -> None:
        names = [p.name for p in predicates]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate predicate names: {names}")
        self.predicates = tuple(predicates)

    @property
    def names(self) -> tuple[str, ...]:
        """The predicates' signatures, e.g. ``('dist(Axis, Qual)', 'holding')``, as policies
        save them."""
        return tuple(str(p) for p in self.predicates)

    def rstate(self, frame: Frame) -> RState:
        """The r-state of ``frame``: every atom of every predicate that holds."""
        atoms: list[Atom] = []
        for p in self.predicates:
            atoms.extend(p.atoms(frame))
        return RState.of(atoms)
