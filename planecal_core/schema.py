"""The schema of planecal's documents, carried by the dataclasses themselves.

A *record* is a frozen dataclass derived from `Record` whose fields are made
with `key`, `section` or `sections`: each field's metadata says the kind of
its value, its shape, its default, its check, the document's name for it and
how the document's value becomes the model's (degrees to radians, mm to m, a
normal to a unit normal). `parse_record` builds a record from a parsed
document (TOML or JSON) and collects every problem with its key path;
`record_table` writes the record back as the document `parse_record` reads.
The profile (`planecal_core.profile`), its plate tables
(`planecal_core.profile.PlateTable`, which become the model's plain
`planecal_core.plane.Plate`) and the cell truth (`planecal_core.truth`) are
records, so each of their keys is listed once, in the field that holds it.

Every number a document gives must be finite, and pass its key's check:
most are a `Range` (``check=Range(1, 65535)``), so the bounds of each key
are declared with it and named by the message
(``connection.rt_port: expected a value from 1 to 65535, got 99999``).
"""

from __future__ import annotations

import reprlib
from collections.abc import Callable, Mapping
from dataclasses import MISSING, Field, dataclass, field, fields
from enum import Enum
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError

#: The metadata entry of a record's field that holds its `Key`.
SCHEMA = "planecal.schema"
#: A default that says: the key must be given.
REQUIRED: Any = object()
#: What a parser returns for a value it has reported a problem with.
INVALID: Any = object()
#: Columns of a DH row (m and rad).
DH_COLUMNS = ("d", "a", "alpha", "theta")
#: How many tables an array of tables may hold unless its key says otherwise.
MAX_TABLES = 100
#: How many problems one message lists before it counts the rest.
MAX_PROBLEMS = 20

#: Values quoted in messages: a few levels and items of them, so a message stays one short line.
_QUOTE = reprlib.Repr()
_QUOTE.maxlevel, _QUOTE.maxlist, _QUOTE.maxdict, _QUOTE.maxstring, _QUOTE.maxother, _QUOTE.maxlong = 3, 8, 8, 40, 40, 40

R = TypeVar("R", bound="Record")
Check = Callable[[Any], "str | None"]


class Kind(Enum):
    """What a key holds, in the document and in the model."""

    STRING = "string"
    BOOLEAN = "boolean"
    NUMBER = "number"  # float
    INTEGER = "integer"  # int
    ARRAY = "array"  # numbers of a shape: a read-only float ndarray
    INTEGERS = "integers"  # a list of integers: tuple of int
    DH = "dh"  # 6 tables { d, a, alpha, theta }: a read-only (6, 4) ndarray
    TABLE = "table"  # one record (a TOML section)
    TABLES = "tables"  # one or more records (a TOML array of tables)


def _identity(value: NDArray[np.float64]) -> NDArray[np.float64]:
    return value


def _mm_to_m(value: NDArray[np.float64]) -> NDArray[np.float64]:
    return value * 1e-3


def _m_to_mm(value: NDArray[np.float64]) -> NDArray[np.float64]:
    return value * 1e3


def _unit(value: NDArray[np.float64]) -> NDArray[np.float64]:
    return value / np.linalg.norm(value)


@dataclass(frozen=True)
class Convert:
    """From a document's value to the model's and back (arrays only).

    Attributes
    ----------
    to_model, to_document : callable (ndarray) -> ndarray
    """

    to_model: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    to_document: Callable[[NDArray[np.float64]], NDArray[np.float64]]


DEGREES = Convert(np.radians, np.degrees)
MILLIMETRES = Convert(_mm_to_m, _m_to_mm)
#: Any non-zero vector in the document, the unit vector in the model.
UNIT_VECTOR = Convert(_unit, _identity)


def readonly(value: ArrayLike) -> NDArray[np.float64]:
    """A read-only float copy of an array.

    Parameters
    ----------
    value : array-like, any shape

    Returns
    -------
    ndarray, the same shape
    """
    out = np.array(value, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Key:
    """The schema of one field of a record: what the document holds there,
    and what the model makes of it.

    Attributes
    ----------
    kind : Kind
    shape : tuple of int or None
        Of an ARRAY or INTEGERS value; None entries take any length.
    default : object
        In the document's units; `REQUIRED` when the key must be given.
    check : callable (value) -> str or None, optional
        The problem with a well-formed value, or None.
    name : str or None
        The document's key when it is not the field's name.
    convert : Convert or None
        From the document's units to the model's (ARRAY only).
    record : type or None
        The record type of a TABLE or TABLES value.
    aliases : tuple of str
        Older documents' names for the key, read but not written.
    limit : int
        The most tables a TABLES value may hold (`MAX_TABLES`).
    model : type or None
        The plain frozen dataclass a TABLE or TABLES value becomes in the
        model, with the same fields as `record` (None: the record itself).
    """

    kind: Kind
    shape: tuple[int | None, ...] = ()
    default: Any = REQUIRED
    check: Check | None = None
    name: str | None = None
    convert: Convert | None = None
    record: type[Record] | None = None
    aliases: tuple[str, ...] = ()
    limit: int = MAX_TABLES
    model: type | None = None

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def coerce(self, value: Any) -> Any:
        """The stored form of a model value given in code: arrays read-only, sequences tuples."""
        if value is None:
            return None
        if self.kind in (Kind.ARRAY, Kind.DH):
            return readonly(value)
        if self.kind is Kind.INTEGERS:
            return tuple(int(v) for v in value)
        if self.kind is Kind.TABLES:
            return tuple(self._as_model(v) for v in value)
        if self.kind is Kind.TABLE:
            return self._as_model(value)
        return value

    def _as_model(self, record: Any) -> Any:
        """The model's object of a parsed record (itself when the key names no model type)."""
        if self.model is None or not isinstance(record, Record):
            return record
        return self.model(**{f.name: getattr(record, f.name) for f in fields(record)})

    def _as_record(self, value: Any) -> Record:
        """The record of a model object, for writing it."""
        assert self.record is not None
        if isinstance(value, Record):
            return value
        return self.record(**{f.name: getattr(value, f.name) for f in fields(self.record)})

    def to_model(self, value: Any) -> Any:
        """The model's value of a checked document value (or of the default)."""
        if value is not None and self.kind is Kind.ARRAY:
            value = np.array(value, dtype=float)
            if self.convert is not None:
                value = self.convert.to_model(value)
        return self.coerce(value)

    def default_value(self) -> Any:
        """The model's value when the document leaves the key out."""
        if self.kind is Kind.TABLE and self.default is not None:
            assert self.record is not None
            return self.record()
        return self.to_model(self.default)

    def to_document(self, value: Any) -> Any:
        """The document's value (plain lists, numbers, tables) of a model value, or None."""
        if value is None:
            return None
        if self.kind is Kind.ARRAY:
            return (value if self.convert is None else self.convert.to_document(value)).tolist()
        if self.kind is Kind.DH:
            return [dict(zip(DH_COLUMNS, map(float, row))) for row in value]
        if self.kind is Kind.INTEGERS:
            return [int(v) for v in value]
        if self.kind is Kind.NUMBER:
            return float(value)
        if self.kind is Kind.TABLE:
            return record_table(self._as_record(value))
        if self.kind is Kind.TABLES:
            return [record_table(self._as_record(v)) for v in value]
        return value


def key(kind: Kind, shape: tuple[int | None, ...] = (), *, default: Any = REQUIRED, check: Check | None = None,
        name: str | None = None, convert: Convert | None = None, aliases: tuple[str, ...] = (),
        positional: bool = False) -> Any:
    """A record field holding one value.

    Parameters
    ----------
    kind : Kind
    shape : tuple of int or None
    default : object
        In the document's units; leave out for a required key.
    check, name, convert, aliases
        See `Key`.
    positional : bool
        An optional key whose field has no default all the same, so that it
        stays before required fields (code passes it by position); a document
        that leaves it out still gets `default`.

    Returns
    -------
    dataclasses.Field
    """
    spec = Key(kind, shape, default, check, name, convert, aliases=aliases)
    return field(metadata={SCHEMA: spec}) if positional else _field(spec)


def section(record: type[Record], *, name: str | None = None, required: bool = True, absent_none: bool = False) -> Any:
    """A record field holding one record (a TOML section); optional ones default to the record's defaults.

    With `absent_none` the field is None when the document leaves it out
    (and a None is not written back): a table whose absence means something
    a reader should not see written out (``[robot] base``, identity).
    """
    default = None if absent_none else REQUIRED if required else {}
    return _field(Key(Kind.TABLE, default=default, name=name, record=record))


def sections(record: type[Record], *, name: str | None = None, limit: int = MAX_TABLES,
             model: type | None = None) -> Any:
    """A record field holding one to `limit` records (a TOML array of tables), a tuple in the model.

    With `model`, each record becomes that plain frozen dataclass of the
    same fields (and is written back from one): the model's type need not
    know the schema.
    """
    return _field(Key(Kind.TABLES, name=name, record=record, limit=limit, model=model))


def _field(spec: Key) -> Any:
    if spec.required:
        return field(metadata={SCHEMA: spec})
    return field(default_factory=spec.default_value, metadata={SCHEMA: spec})


def _keys(cls: type[Record] | Record) -> dict[str, tuple[Field[Any], Key]]:
    """The document's keys of a record type, in field order, with their fields and schemas."""
    return {spec.name or f.name: (f, spec) for f in fields(cls) if (spec := f.metadata.get(SCHEMA)) is not None}


class Record:
    """Base of the frozen dataclasses whose fields carry a `Key`.

    On construction every value is stored in its kind's form (`Key.coerce`):
    arrays as read-only float copies, integer lists and record lists as
    tuples, so a record can be shared without being changed behind its back.
    """

    # Set by @dataclass on each record type; declared so that type checkers take records for dataclasses.
    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]

    def __post_init__(self) -> None:
        for f, spec in _keys(self).values():
            object.__setattr__(self, f.name, spec.coerce(getattr(self, f.name)))


# --- checks of well-formed values ------------------------------------------------


def finite(value: Any) -> str | None:
    return None if np.all(np.isfinite(value)) else "expected finite numbers"


@dataclass(frozen=True)
class Range:
    """The check of a number, or of each number of an array: within [low, high] (open ends excluded).

    Attributes
    ----------
    low, high : float or None
        None: no bound on that side.
    low_open, high_open : bool
        The bound itself is outside the range.
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __call__(self, value: Any) -> str | None:
        v = np.asarray(value, dtype=float)
        inside = np.ones(v.shape, dtype=bool)
        if self.low is not None:
            inside &= (v > self.low) if self.low_open else (v >= self.low)
        if self.high is not None:
            inside &= (v < self.high) if self.high_open else (v <= self.high)
        return None if np.all(inside) else f"expected {self.expected}"

    @property
    def expected(self) -> str:
        """What the range says, e.g. ``a value from 1 to 65535`` or ``a positive value``."""
        if self.low == 0 and self.low_open and self.high is None:
            return "a positive value"
        if self.low is not None and self.high is not None and not (self.low_open or self.high_open):
            return f"a value from {_bound(self.low)} to {_bound(self.high)}"
        bounds = [f"{'>' if self.low_open else '>='} {_bound(self.low)}" if self.low is not None else "",
                  f"{'<' if self.high_open else '<='} {_bound(self.high)}" if self.high is not None else ""]
        return "a value " + " and ".join(b for b in bounds if b)


def _bound(x: float) -> str:
    """A range's bound as a message writes it: whole numbers in full (65535, 1000000)."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


positive = Range(0, low_open=True)
nonnegative = Range(0)
#: A UDP port that something can be sent to.
port = Range(1, 65535)


def nonzero(value: Any) -> str | None:
    return None if np.linalg.norm(value) > 0 else "expected a non-zero vector"


# --- parsing ----------------------------------------------------------------------


class Problems:
    """Collects every problem of one document, so that one load reports them all.

    Parameters
    ----------
    source : str
        The document's name (a path), first in the error message.
    """

    def __init__(self, source: str) -> None:
        self.source = source
        self.items: list[str] = []

    def __len__(self) -> int:
        return len(self.items)

    def add(self, where: str, message: str) -> Any:
        """Note a problem at key path `where`; returns `INVALID`, for a parser to pass on."""
        self.items.append(f"{where}: {message}")
        return INVALID

    def raise_if_any(self) -> None:
        """Raise one `InputError` naming the source and its problems (one line), if there are any.

        The first `MAX_PROBLEMS` are listed, the rest counted; characters
        that would break the line (a key's newline) are escaped.
        """
        if self.items:
            shown = self.items[:MAX_PROBLEMS]
            more = len(self.items) - len(shown)
            text = f"{self.source}: " + "; ".join(shown) + (f"; and {more} more problem(s)" if more else "")
            raise InputError(one_line(text))


def one_line(text: str) -> str:
    """`text` with every character that is not printable (a newline, a control code) escaped."""
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


def quote(value: Any) -> str:
    """A short repr of a document's value, for messages: a few levels and items of it."""
    return _QUOTE.repr(value)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_integer(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _shape_of(value: Any, depth: int) -> tuple[int, ...] | None:
    """The shape of nested lists of numbers at most `depth` deep, or None when ragged, deeper or not numbers."""
    if isinstance(value, list):
        if depth == 0:
            return None
        inner = {_shape_of(v, depth - 1) for v in value}
        if len(inner) == 1:
            sub = inner.pop()
            return None if sub is None else (len(value),) + sub
        return None if inner else (0,)
    return () if _is_number(value) else None


def _floats(value: Any) -> NDArray[np.float64] | None:
    """Numbers (nested lists of them) as floats; None when one is an integer too large for a float."""
    try:
        return np.array(value, dtype=float)
    except OverflowError:
        return None


def parse_value(spec: Key, where: str, value: Any, problems: Problems) -> Any:
    """The model's value of one document value, or `INVALID` after noting its problem.

    Every number must be finite (a float's NaN or infinity is refused, and
    an integer too large for a float), then pass the key's check (a `Range`
    or another).

    Parameters
    ----------
    spec : Key
    where : str
        The key path, for messages.
    value : object
        As parsed from TOML or JSON.
    problems : Problems
    """
    kind = spec.kind
    if kind is Kind.STRING and not isinstance(value, str):
        return problems.add(where, f"expected a string, got {quote(value)}")
    if kind is Kind.BOOLEAN and not isinstance(value, bool):
        return problems.add(where, f"expected true or false, got {quote(value)}")
    if kind is Kind.INTEGER and not _is_integer(value):
        return problems.add(where, f"expected an integer, got {quote(value)}")
    if kind in (Kind.NUMBER, Kind.INTEGER):
        if not _is_number(value):
            return problems.add(where, f"expected a number, got {quote(value)}")
        number = _floats(value)
        if number is None or not np.isfinite(number):
            return problems.add(where, f"expected a finite number, got {quote(value)}")
        if kind is Kind.NUMBER:
            value = float(value)
    if kind is Kind.DH:
        return _parse_dh(where, value, problems)
    if kind is Kind.TABLE:
        assert spec.record is not None
        if not isinstance(value, Mapping):
            return problems.add(where, "expected a table")
        return parse_record(spec.record, value, problems, where)
    if kind is Kind.TABLES:
        assert spec.record is not None
        if not isinstance(value, list) or not value:
            return problems.add(where, f"expected one or more tables ([[{where}]])")
        if len(value) > spec.limit:
            # Refused before any is read: each table costs memory and time later on.
            return problems.add(where, f"expected at most {spec.limit} tables, got {len(value)}")
        record = spec.record
        parsed = [parse_value(Key(Kind.TABLE, record=record), f"{where}[{i}]", t, problems)
                  for i, t in enumerate(value)]
        return INVALID if any(p is INVALID for p in parsed) else tuple(parsed)
    if kind in (Kind.ARRAY, Kind.INTEGERS):
        shape = _shape_of(value, len(spec.shape))
        want = "x".join("N" if n is None else str(n) for n in spec.shape)
        if shape is None or len(shape) != len(spec.shape) or any(w is not None and w != s
                                                                  for w, s in zip(spec.shape, shape)):
            return problems.add(where, f"expected an array of {want} numbers, got {quote(value)}")
        if kind is Kind.INTEGERS and not all(_is_integer(v) for v in value):
            return problems.add(where, f"expected integers, got {quote(value)}")
        numbers = _floats(value)
        if numbers is None or finite(numbers) is not None:
            return problems.add(where, f"expected finite numbers, got {quote(value)}")
    if spec.check is not None:
        message = spec.check(np.array(value, dtype=float) if kind is Kind.ARRAY else value)
        if message:
            return problems.add(where, f"{message}, got {quote(value)}")
    return spec.to_model(value)


def _parse_dh(where: str, rows: Any, problems: Problems) -> Any:
    if not isinstance(rows, list) or len(rows) != 6:
        return problems.add(where, "expected 6 rows of { d, a, alpha, theta }")
    out = np.zeros((6, 4))
    before = len(problems)
    for i, row in enumerate(rows):
        if not isinstance(row, Mapping):
            problems.add(f"{where}[{i}]", "expected a table { d, a, alpha, theta }")
            continue
        unknown = set(row) - set(DH_COLUMNS)
        if unknown:
            problems.add(f"{where}[{i}]", f"unknown keys {sorted(unknown)}")
        for j, name in enumerate(DH_COLUMNS):
            if name not in row:
                problems.add(f"{where}[{i}].{name}", "missing (m or rad)")
            elif not _is_number(row[name]) or (number := _floats(row[name])) is None or not np.isfinite(number):
                problems.add(f"{where}[{i}].{name}", f"expected a finite number, got {quote(row[name])}")
            else:
                out[i, j] = row[name]
    return INVALID if len(problems) > before else readonly(out)


def parse_record(cls: type[R], table: Mapping[str, Any], problems: Problems, prefix: str = "") -> R:
    """Build a record from a document's table; `INVALID` when it has problems (all noted).

    A key whose value is None (JSON null) counts as left out; a left-out key
    takes its default, and a required one is a problem. A record whose every
    key is a table names them sections in its messages.

    Parameters
    ----------
    cls : type
        A record type.
    table : mapping
    problems : Problems
    prefix : str
        The table's key path, for messages ("" at the top).

    Returns
    -------
    cls instance, or INVALID
    """
    keys = _keys(cls)
    noun = "section" if all(spec.kind in (Kind.TABLE, Kind.TABLES) for _, spec in keys.values()) else "key"
    known = set(keys) | {alias for _, spec in keys.values() for alias in spec.aliases}
    before = len(problems)
    for name in sorted(set(table) - known):
        problems.add(_join(prefix, name), f"unknown {noun} (expected one of {', '.join(keys)})")
    values = {}
    for name, (f, spec) in keys.items():
        given = [k for k in (name, *spec.aliases) if table.get(k) is not None]
        if given:
            value = parse_value(spec, _join(prefix, given[0]), table[given[0]], problems)
            if value is not INVALID:
                values[f.name] = value
        elif spec.required:
            problems.add(_join(prefix, name), "missing" if noun == "key" else "missing section")
        elif f.default is MISSING and f.default_factory is MISSING:
            values[f.name] = spec.default_value()
    return INVALID if len(problems) > before else cls(**values)


def record_table(record: Record) -> dict[str, Any]:
    """The document's table of a record, in the schema `parse_record` reads.

    Keys whose value is None or the empty string are left out: reading
    gives them back as their defaults.
    """
    out = {}
    for name, (f, spec) in _keys(record).items():
        value = spec.to_document(getattr(record, f.name))
        if value is not None and value != "":
            out[name] = value
    return out
