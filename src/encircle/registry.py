"""A name -> factory registry whose errors list what is registered."""

from __future__ import annotations

import inspect
import itertools
import re
import threading
import weakref
from collections.abc import Callable, Iterator, Mapping
from typing import Any, ClassVar, Generic, TypeVar

from encircle.errors import RegistryError, ValidationError

__all__ = ["Registry", "check_options", "NAME_PATTERN"]

T = TypeVar("T")

#: What a registered name must match (``re.fullmatch``): the names of plan files and
#: episode ids (:mod:`encircle.experiments.plan`).
NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]*"
_NAME_RE = re.compile(NAME_PATTERN)


#: Registration numbers (:meth:`Registry.serial`), one per registration in the process.
_SERIALS = itertools.count()


class Registry(Generic[T]):
    """Maps names to factories of one kind of component.

    Parameters
    ----------
    kind : str
        What is registered ("strategy", "evader"), used in error messages.
    note : str
        What the components are for (``"for several evaders: team games"``), told by the
        unknown-name error of every other registry when the name is one of this
        registry's: that error names the registries that have the name, with their notes.
    """

    #: Every registry of the process, for the unknown-name hint of :meth:`get`.
    _ALL: ClassVar[weakref.WeakSet[Registry[Any]]] = weakref.WeakSet()

    def __init__(self, kind: str, *, note: str = "") -> None:
        self.kind = kind
        self.note = note
        self._entries: dict[str, Callable[..., T]] = {}
        self._docs: dict[str, str] = {}
        self._serials: dict[str, int] = {}
        Registry._ALL.add(self)

    def register(
        self, name: str, factory: Callable[..., T], *, summary: str = "", replace: bool = False
    ) -> None:
        """Register ``factory`` under ``name``.

        Parameters
        ----------
        name : str
            What ``encircle list``, the error messages, plan files and episode ids show:
            letters, digits, ``.``, ``_`` and ``-``, starting with a letter or digit
            (:data:`NAME_PATTERN`; a ``/`` would make an episode id ambiguous, and a ``,``,
            ``=`` or space could not be written on the command line's ``--only AXIS=A,B``).
        factory : callable
            Called with keyword options only, ``factory(**options)``: a class or a function.
        summary : str
            One-line description (``encircle list``).
        replace : bool
            Replace an entry already registered under ``name`` (e.g. when a notebook cell
            that registers a component runs again). By default re-registering a name is an
            error, so that two components cannot silently share it.

        Raises
        ------
        RegistryError
            ``name`` is not a string of :data:`NAME_PATTERN`, ``factory`` is not callable,
            or ``name`` is already registered and ``replace`` is False.
        """
        if not isinstance(name, str) or not name.strip():
            raise RegistryError(
                f"{self.kind} name must be a non-empty string, got {name!r} ({type(name).__name__})"
            )
        if not _NAME_RE.fullmatch(name):
            raise RegistryError(
                f"{self.kind} name must be letters, digits, '.', '_' and '-', starting with a "
                f"letter or digit (it appears in episode ids, plan files and --only lists), "
                f"got {name!r}"
            )
        if not callable(factory):
            raise RegistryError(
                f"{self.kind} {name!r}: the factory must be callable (a class or a function "
                f"taking keyword options), got {factory!r} ({type(factory).__name__})"
            )
        if not isinstance(summary, str):
            raise RegistryError(
                f"{self.kind} {name!r}: summary must be a string, got {type(summary).__name__}"
            )
        if name in self._entries and not replace:
            raise RegistryError(
                f"{self.kind} {name!r} is already registered; pass replace=True to replace it"
            )
        self._entries[name] = factory
        self._docs[name] = summary
        self._serials[name] = next(_SERIALS)

    def get(self, name: str) -> Callable[..., T]:
        """The factory registered under ``name``.

        Raises
        ------
        RegistryError
            ``name`` is not registered: the message lists the registered names and, when
            another registry has ``name`` (``'split'``, a team evader, asked of the
            evaders), says which, with its ``note``.
        """
        try:
            return self._entries[name]
        except KeyError:
            raise RegistryError(
                f"unknown {self.kind} {name!r}; registered: {', '.join(self.names())}"
                f"{self._elsewhere(name)}"
            ) from None

    def _elsewhere(self, name: Any) -> str:
        """``"; 'split' is registered as a team evader (<note>)"``, or ``""``."""
        if not isinstance(name, str):
            return ""
        others = sorted(
            (r for r in list(Registry._ALL) if r is not self and name in r._entries),
            key=lambda r: r.kind,
        )
        kinds = [f"a {r.kind}" + (f" ({r.note})" if r.note else "") for r in others]
        return f"; {name!r} is registered as {' and as '.join(kinds)}" if kinds else ""

    def serial(self, name: str) -> int:
        """A number that differs for every registration of ``name`` in this process.

        What a cache of results built by a registered factory keys them by, so that a name
        registered again (``replace=True``, a notebook cell run again) is not served the
        results of the factory it replaced. Raises as :meth:`get` for an unknown name.
        """
        self.get(name)
        return self._serials.get(name, -1)

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._entries)

    def summary(self, name: str) -> str:
        """One-line description given at registration."""
        self.get(name)
        return self._docs[name]

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())


def as_options(value: Any, field: str) -> dict[str, Any]:
    """``value`` as a dict of keyword options (None: none), or a :class:`ValidationError`.

    Options are passed as ``factory(**options)``, so they must be a mapping whose keys are
    option names (strings); anything else would fail inside the call with Python's own
    ``TypeError``. ``field`` names the argument in the message (e.g.
    ``"strategy_options"``).
    """
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValidationError(
            f"{field} must be a mapping of option names to values (a dict) or None, got "
            f"{value!r:.80} ({type(value).__name__})"
        )
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        raise ValidationError(
            f"{field}: option names must be strings, got {bad[0]!r} ({type(bad[0]).__name__})"
        )
    return dict(value)


def check_options(factory: Callable[..., Any], options: Mapping[str, Any], what: str) -> None:
    """Raise :class:`~encircle.errors.ValidationError` if ``factory`` cannot take ``options``.

    The options are bound to the factory's signature before it is called, so a misspelt
    or unknown option is an error that names it and lists the accepted ones (not Python's
    ``TypeError`` from the call). A factory whose signature cannot be read, or that takes
    ``**kwargs``, is left to the call itself. No options: nothing to check (the common
    case, at every episode's start: reading a signature costs tens of microseconds).
    """
    if not options:
        return
    accepted = _accepted_options(factory)
    if accepted is None:
        return
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise ValidationError(
            f"{what}: unknown option{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(k) for k in unknown)}; it accepts "
            f"{', '.join(accepted) if accepted else 'no options'}"
        )


def _accepted_options(factory: Callable[..., Any]) -> tuple[str, ...] | None:
    """The keyword parameters of ``factory`` (None: it takes ``**kwargs`` or has none known).

    Read once per factory object (:func:`inspect.signature` costs a few hundred
    microseconds, at every episode whose scenario file gives options, e.g. the paper's
    ``[tube]`` table): the cache is keyed by identity, holds the factory itself (so its
    id cannot be reused while it is cached) and keeps the :data:`_OPTIONS_KEPT` factories
    read last. A factory whose signature is changed after its first check keeps the first.
    """
    entry = _OPTIONS.get(id(factory))
    if entry is not None and entry[0] is factory:
        return entry[1]
    accepted = _read_options(factory)
    with _OPTIONS_LOCK:
        _OPTIONS[id(factory)] = (factory, accepted)
        while len(_OPTIONS) > _OPTIONS_KEPT:
            _OPTIONS.pop(next(iter(_OPTIONS)))
    return accepted


#: How many factories' accepted options :func:`_accepted_options` keeps.
_OPTIONS_KEPT = 256
_OPTIONS: dict[int, tuple[Callable[..., Any], tuple[str, ...] | None]] = {}
_OPTIONS_LOCK = threading.Lock()


def _read_options(factory: Callable[..., Any]) -> tuple[str, ...] | None:
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return None
    params = sig.parameters.values()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return tuple(
        p.name
        for p in params
        if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    )
