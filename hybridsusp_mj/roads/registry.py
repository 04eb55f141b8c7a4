"""The road kinds by spec name, each with its spec grammar declared once; the spec parser.

A spec is ``KIND[:ARGS]``. ARGS are items separated by ``:`` or ``,``: positional items first,
in the order the kind declares them, then ``key=value`` items. A kind declares its keys (name,
type, unit, the road field each sets, whether required or positional) with
:func:`road_kind` on its road class; defaults are the road class's own field defaults. Kinds whose
items are not ``key=value`` (``steps``, ``csv``) bring their own reader and usage line.
:func:`parse_road_spec` looks the kind up, reads the items against the declaration, converts and
checks them, and builds the road; every error is one line naming the spec, the problem and the
kind's grammar (or, for an unknown kind, the kinds there are).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hybridsusp_mj.roads.base import Road

__all__ = ["Key", "RoadKind", "ROAD_KINDS", "road_kind", "parse_road_spec", "road_spec_help"]


@dataclass(frozen=True)
class Key:
    """One key of a road kind's spec."""

    name: str
    """Spec key (``height``, ``rise`` ...)."""
    unit: str
    """Unit or admissible values, for the help (``m``, ``m/s``, ``A .. H``)."""
    value_type: type = float
    """float, int or str: how the item's text converts."""
    field_name: str | None = None
    """Argument of the road's constructor that the key sets; None: the key's own name."""
    required: bool = False
    positional: bool = False
    """Also accepted as a positional item, in declaration order."""

    @property
    def argument(self) -> str:
        return self.field_name or self.name

    def parse(self, text: str) -> Any:
        """The item's value, or a one-line ValueError naming the key."""
        if self.value_type is str:
            return text
        try:
            return self.value_type(text)
        except ValueError:
            what = "an integer" if self.value_type is int else "a number"
            raise ValueError(f"{self.name}={text!r} is not {what}") from None


@dataclass(frozen=True)
class RoadKind:
    """A road kind: its spec name, road class, keys, and how its spec turns into a road."""

    name: str
    summary: str
    """What the road is, in a few words, for the help."""
    road: type[Road]
    keys: tuple[Key, ...]
    forms: tuple[tuple[str, ...], ...] = ()
    """Alternative key groups (``("length", "speed"), ("duration",)``): the first key of exactly
    one group must be given, and then the rest of that group; keys only the other groups hold
    are ignored."""
    build: Callable[[dict[str, Any]], Road] | None = None
    """Road from the values by constructor argument (a key's ``field_name``, else its name);
    None: the road class itself."""
    reader: Callable[[RoadKind, str], dict[str, Any]] | None = None
    """Values by key name from the ARGS text, for kinds whose items are not ``key=value``;
    None: the positional-then-keyword reader."""
    custom_usage: str | None = None
    """Usage of a kind with its own reader; None: made from the positional keys."""

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)

    def default(self, key: Key) -> Any:
        """The road class's default for the key's field; None where it has none."""
        for f in dataclasses.fields(self.road):  # type: ignore[arg-type]
            if f.name == key.argument and f.default is not dataclasses.MISSING:
                return f.default
        return None

    def usage(self) -> str:
        """The kind's items in brief: ``step:HEIGHT[:TIME[:RISE]]``."""
        if self.custom_usage is not None:
            return self.custom_usage
        positional = [k for k in self.keys if k.positional]
        required = [k for k in positional if k.required]
        optional = positional[len(required):]
        return (self.name + "".join(f":{k.name.upper()}" for k in required)
                + "".join(f"[:{k.name.upper()}" for k in optional) + "]" * len(optional))

    def grammar(self) -> str:
        """One line: the usage and each key with its unit, default or requirement."""
        described = []
        for k in self.keys:
            default = self.default(k)
            note = "required" if k.required else None if default is None else f"default {default!r}"
            described.append(f"{k.name} ({', '.join(filter(None, (k.unit, note)))})")
        items = " with " if self.reader else " or key=value items "
        forms = f"; either {_either(self.forms)}" if self.forms else ""
        return self.usage() + items + ", ".join(described) + forms

    def parse(self, rest: str) -> Road:
        values = (self.reader or _read_items)(self, rest)
        if self.forms:
            values = _choose_form(self.forms, values)
        keys = {k.name: k.argument for k in self.keys}
        arguments = {keys.get(name, name): value for name, value in values.items()}
        return self.build(arguments) if self.build else self.road(**arguments)


def _either(forms: tuple[tuple[str, ...], ...]) -> str:
    return " or ".join(f"{f[0]} (with {', '.join(f[1:])})" if len(f) > 1 else f[0] for f in forms)


def _choose_form(forms: tuple[tuple[str, ...], ...], values: dict[str, Any]) -> dict[str, Any]:
    chosen = [f for f in forms if f[0] in values]
    if len(chosen) != 1:
        raise ValueError(f"give either {_either(forms)}")
    missing = [k for k in chosen[0][1:] if k not in values]
    if missing:
        raise ValueError(f"{chosen[0][0]} needs {', '.join(missing)}")
    others = {k for f in forms if f is not chosen[0] for k in f} - set(chosen[0])
    return {k: v for k, v in values.items() if k not in others}


def _read_items(kind: RoadKind, rest: str) -> dict[str, Any]:
    """Positional items mapped to the kind's positional keys, then ``key=value`` items; values
    by key name."""
    rest = rest.strip()
    items = [i.strip() for i in re.split(r"[:,]", rest)] if rest else []
    if not all(items):
        raise ValueError("empty item")
    positional = [k.name for k in kind.keys if k.positional]
    allowed = [k.name for k in kind.keys]
    given: dict[str, Any] = {}
    keywords = False
    for i, item in enumerate(items):
        keywords = keywords or "=" in item
        if "=" in item:
            name, text = (s.strip() for s in item.split("=", 1))
        elif keywords:
            raise ValueError(f"positional item {item!r} after keyword items")
        elif i < len(positional):
            name, text = positional[i], item
        else:
            raise ValueError(f"too many positional items for {kind.name!r}")
        if name not in allowed:
            raise ValueError(f"unknown key {name!r} for {kind.name!r} "
                             f"(allowed: {', '.join(sorted(allowed))})")
        if name in given:
            raise ValueError(f"key {name!r} given twice")
        given[name] = kind.key(name).parse(text)
    missing = sorted(k.name for k in kind.keys if k.required and k.name not in given)
    if missing:
        raise ValueError(f"missing {', '.join(missing)}")
    return given


ROAD_KINDS: dict[str, RoadKind] = {}
"""Every road kind by spec name, in registration order."""


def road_kind(name: str, summary: str, *keys: Key, forms: tuple[tuple[str, ...], ...] = (),
              build: Callable[[dict[str, Any]], Road] | None = None,
              reader: Callable[[RoadKind, str], dict[str, Any]] | None = None,
              usage: str | None = None) -> Callable[[type[Road]], type[Road]]:
    """Class decorator: register the road class under spec ``name`` with its grammar (see
    :class:`RoadKind`) and set its ``kind``."""

    def register(cls: type[Road]) -> type[Road]:
        if name in ROAD_KINDS:
            raise ValueError(f"road kind {name!r} registered twice")
        cls.kind = name
        ROAD_KINDS[name] = RoadKind(name, summary, cls, keys, forms, build, reader, usage)
        return cls

    return register


def parse_road_spec(spec: str) -> Road:
    """Road from a command-line spec ``KIND[:ARGS]``, e.g. ``iso:C:20`` (kinds: :func:`road_spec_help`).

    Raises a one-line ValueError naming the spec, the problem and the kind's grammar.
    """
    name, _, rest = str(spec).strip().partition(":")
    name = name.strip().lower()
    kind = ROAD_KINDS.get(name)
    if kind is None:
        why = "empty spec" if not name else f"unknown kind {name!r}"
        usages = ", ".join(k.usage() for k in ROAD_KINDS.values())
        raise ValueError(f"road spec {spec!r}: {why}; allowed kinds: {', '.join(ROAD_KINDS)}; "
                         f"forms (then key=value items): {usages}")
    try:
        return kind.parse(rest)
    except ValueError as exc:
        raise ValueError(f"road spec {spec!r}: {exc}; allowed: {kind.grammar()}") from None


def road_spec_help() -> str:
    """Every kind with its summary and grammar, for command-line help."""
    lines = ["road specs KIND[:ARGS]: positional items first, then key=value items, separated by",
             "':' or ','; times in s, lengths in m, speeds in m/s, frequencies in Hz."]
    for kind in ROAD_KINDS.values():
        lines += [f"  {kind.name:<8} {kind.summary}", f"  {'':<8} {kind.grammar()}"]
    return "\n".join(lines)
