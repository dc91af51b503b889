"""What a grading child sends back: plain data, encoded by the child, decoded by the parent.

The child (``rldt_course.grading.child``) runs untrusted student code, so everything it sends is
treated as untrusted input.  It is JSON of plain values only -- numbers, strings, booleans, None,
lists and tagged objects for the few types the graded tests compare -- never pickle, so decoding
it cannot run code.  ``decode`` rebuilds numpy arrays, pandas frames and series, tuples, sets,
dicts with any plain keys, and ``StudentObject`` records (an object's class name and its fields)
for the student's own classes; anything else arrives as an ``Unsupported`` marker that fails the
comparison with a message saying what was returned.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_DEPTH = 200  # deeper than any tree a graded test grows; deeper data is refused
MAX_ITEMS = 2_000_000  # values per message: a flood is cut short, not shipped
_NUMERIC_KINDS = "biuf"  # bool, signed, unsigned, float: the only array dtypes sent back


class EncodingError(ValueError):
    """A value the child cannot send (too deep, too big, or of a type with no plain form)."""


class DecodingError(ValueError):
    """A message from the child that is not well-formed plain data."""


@dataclass(frozen=True)
class Unsupported:
    """Stands for a returned value that has no plain form (a function, a generator, ...)."""

    type_name: str

    def __repr__(self) -> str:
        return f"<a {self.type_name} object (not plain data)>"


class StudentObject:
    """An object of the student's (or any non-plain) class, as its class name and its fields.

    ``obj.type_name`` is the class's name; every field is an attribute, so a test reads
    ``split.feature`` as it would on the real object.
    """

    def __init__(self, type_name: str, fields: dict[str, Any]):
        self.type_name = type_name
        self.fields = fields
        for name, value in fields.items():
            if name.isidentifier() and name not in ("type_name", "fields"):
                setattr(self, name, value)

    def __repr__(self) -> str:
        inside = ", ".join(f"{k}={v!r}" for k, v in self.fields.items())
        return f"{self.type_name}({inside})"

    def __eq__(self, other) -> bool:
        return (isinstance(other, StudentObject) and other.type_name == self.type_name
                and other.fields == self.fields)

    __hash__ = None


# ------------------------------------------------------------------------------------------------
# Encoding (in the child)
# ------------------------------------------------------------------------------------------------
def encode(value: Any) -> str:
    """``value`` as the JSON text ``decode`` reads back (raises EncodingError when it cannot)."""
    budget = [MAX_ITEMS]
    return json.dumps(_to_plain(value, 0, budget), allow_nan=True, separators=(",", ":"))


def _to_plain(value: Any, depth: int, budget: list[int]) -> Any:
    if depth > MAX_DEPTH:
        raise EncodingError(f"the returned value is nested more than {MAX_DEPTH} levels deep")
    budget[0] -= 1
    if budget[0] < 0:
        raise EncodingError(f"the returned value holds more than {MAX_ITEMS} items")
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return value if abs(value) < 2**63 else float(value)
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, np.generic):
        if value.dtype.kind in _NUMERIC_KINDS:
            return _to_plain(value.item(), depth, budget)
        if value.dtype.kind in "US":
            return str(value)
        return {"__unsupported__": f"numpy.{type(value).__name__}"}
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in _NUMERIC_KINDS:
            if value.dtype.kind == "O":
                return {"__objects__": [_to_plain(v, depth + 1, budget) for v in value.ravel().tolist()],
                        "shape": list(value.shape)}
            return {"__unsupported__": f"numpy array of dtype {value.dtype}"}
        budget[0] -= value.size
        if budget[0] < 0:
            raise EncodingError(f"the returned value holds more than {MAX_ITEMS} items")
        flat = [_float(v) if isinstance(v, float) else v for v in value.ravel().tolist()]
        return {"__ndarray__": flat, "dtype": value.dtype.str, "shape": list(value.shape)}
    if isinstance(value, tuple):
        return {"__tuple__": [_to_plain(v, depth + 1, budget) for v in value]}
    if isinstance(value, list):
        return [_to_plain(v, depth + 1, budget) for v in value]
    if isinstance(value, (set, frozenset)):
        return {"__set__": [_to_plain(v, depth + 1, budget) for v in value]}
    if isinstance(value, dict):
        return {"__dict__": [[_to_plain(k, depth + 1, budget), _to_plain(v, depth + 1, budget)]
                             for k, v in value.items()]}
    frame = _pandas_plain(value, depth, budget)
    if frame is not None:
        return frame
    if _is_sparse(value):
        return _to_plain(value.toarray(), depth, budget)
    fields = _fields_of(value)
    if fields is not None:
        return {"__object__": type(value).__name__,
                "fields": {str(k): _to_plain(v, depth + 1, budget) for k, v in fields.items()}}
    return {"__unsupported__": type(value).__name__}


def _float(value: float) -> Any:
    if math.isnan(value):
        return {"__float__": "nan"}
    if math.isinf(value):
        return {"__float__": "inf" if value > 0 else "-inf"}
    return value


def _pandas_plain(value: Any, depth: int, budget: list[int]) -> Any:
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - pandas is a dependency
        return None
    if isinstance(value, pd.DataFrame):
        return {"__frame__": [[_to_plain(c, depth + 1, budget), _to_plain(value[c].to_numpy(), depth + 1, budget)]
                              for c in value.columns]}
    if isinstance(value, pd.Series):
        return {"__series__": _to_plain(value.to_numpy(), depth + 1, budget),
                "index": _to_plain(value.index.to_numpy(), depth + 1, budget),
                "name": _to_plain(value.name, depth + 1, budget)}
    return None


def _is_sparse(value: Any) -> bool:
    try:
        import scipy.sparse as sparse
    except ImportError:  # pragma: no cover
        return False
    return sparse.issparse(value)


def _fields_of(value: Any) -> dict | None:
    if isinstance(value, type) or callable(value) and not hasattr(value, "__dict__"):
        return None
    fields = getattr(value, "__dict__", None)
    if isinstance(fields, dict) and not callable(value):
        return dict(fields)
    slots = getattr(type(value), "__slots__", None)
    if slots and not callable(value):
        names = [slots] if isinstance(slots, str) else list(slots)
        return {name: getattr(value, name) for name in names if hasattr(value, name)}
    return None


# ------------------------------------------------------------------------------------------------
# Decoding (in the parent)
# ------------------------------------------------------------------------------------------------
def decode(text: str | bytes) -> Any:
    """The value ``encode`` wrote; DecodingError for anything that is not its plain format."""
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError) as error:
        raise DecodingError(f"not JSON: {error}") from None
    try:
        return _from_plain(raw, 0)
    except RecursionError:
        raise DecodingError("nested too deeply") from None


def decode_answer(text: str | bytes) -> Any:
    """The ``value`` of a child's ``{"kind": "ok", "value": ...}`` answer, decoded."""
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError) as error:
        raise DecodingError(f"not JSON: {error}") from None
    if not isinstance(raw, dict) or "value" not in raw:
        raise DecodingError("an answer without a value")
    try:
        return _from_plain(raw["value"], 0)
    except RecursionError:
        raise DecodingError("nested too deeply") from None


def _from_plain(raw: Any, depth: int) -> Any:
    if depth > MAX_DEPTH + 5:
        raise DecodingError(f"nested more than {MAX_DEPTH} levels deep")
    if raw is None or isinstance(raw, (bool, int, float, str)):
        return raw
    if isinstance(raw, list):
        return [_from_plain(v, depth + 1) for v in raw]
    if not isinstance(raw, dict):
        raise DecodingError(f"unexpected {type(raw).__name__}")
    keys = set(raw)
    if keys == {"__float__"}:
        text = raw["__float__"]
        if text not in ("nan", "inf", "-inf"):
            raise DecodingError(f"bad float {text!r}")
        return float(text)
    if keys == {"__ndarray__", "dtype", "shape"}:
        dtype = np.dtype(_checked_dtype(raw["dtype"]))
        shape = _checked_shape(raw["shape"])
        flat = [_from_plain(v, depth + 1) if isinstance(v, dict) else v for v in _checked_list(raw["__ndarray__"])]
        if any(not isinstance(v, (bool, int, float)) for v in flat):
            raise DecodingError("an array holds something other than numbers")
        array = np.array(flat, dtype=dtype)
        if array.size != int(np.prod(shape)):
            raise DecodingError("an array's data does not fill its shape")
        return array.reshape(shape)
    if keys == {"__objects__", "shape"}:
        values = [_from_plain(v, depth + 1) for v in _checked_list(raw["__objects__"])]
        shape = _checked_shape(raw["shape"])
        array = np.empty(len(values), dtype=object)
        array[:] = values if values else []
        if array.size != int(np.prod(shape)):
            raise DecodingError("an array's data does not fill its shape")
        return array.reshape(shape)
    if keys == {"__tuple__"}:
        return tuple(_from_plain(v, depth + 1) for v in _checked_list(raw["__tuple__"]))
    if keys == {"__set__"}:
        return {_hashable(_from_plain(v, depth + 1)) for v in _checked_list(raw["__set__"])}
    if keys == {"__dict__"}:
        result = {}
        for pair in _checked_list(raw["__dict__"]):
            if not isinstance(pair, list) or len(pair) != 2:
                raise DecodingError("a dict entry is not a [key, value] pair")
            result[_hashable(_from_plain(pair[0], depth + 1))] = _from_plain(pair[1], depth + 1)
        return result
    if keys == {"__frame__"}:
        import pandas as pd

        columns = {}
        for pair in _checked_list(raw["__frame__"]):
            if not isinstance(pair, list) or len(pair) != 2:
                raise DecodingError("a frame column is not a [name, values] pair")
            columns[_hashable(_from_plain(pair[0], depth + 1))] = _from_plain(pair[1], depth + 1)
        try:
            return pd.DataFrame(columns)
        except (ValueError, TypeError) as error:
            raise DecodingError(f"a frame's columns do not fit together: {error}") from None
    if keys == {"__series__", "index", "name"}:
        import pandas as pd

        try:
            return pd.Series(_from_plain(raw["__series__"], depth + 1), index=_from_plain(raw["index"], depth + 1),
                             name=_hashable(_from_plain(raw["name"], depth + 1)))
        except (ValueError, TypeError) as error:
            raise DecodingError(f"a series does not fit its index: {error}") from None
    if keys == {"__object__", "fields"}:
        if not isinstance(raw["__object__"], str) or not isinstance(raw["fields"], dict):
            raise DecodingError("a bad object record")
        return StudentObject(raw["__object__"][:200], {str(k)[:200]: _from_plain(v, depth + 1)
                                                         for k, v in raw["fields"].items()})
    if keys == {"__unsupported__"}:
        return Unsupported(str(raw["__unsupported__"])[:200])
    raise DecodingError(f"an object with unexpected keys {sorted(keys)[:5]}")


def _checked_dtype(text: Any) -> str:
    if not isinstance(text, str) or len(text) > 8:
        raise DecodingError("a bad array dtype")
    try:
        dtype = np.dtype(text)
    except TypeError:
        raise DecodingError(f"a bad array dtype {text!r}") from None
    if dtype.kind not in _NUMERIC_KINDS:
        raise DecodingError(f"an array of dtype {text!r}: only numbers are sent back")
    return text


def _checked_shape(shape: Any) -> tuple[int, ...]:
    if not isinstance(shape, list) or len(shape) > 32 or not all(isinstance(n, int) and n >= 0 for n in shape):
        raise DecodingError("a bad array shape")
    return tuple(shape)


def _checked_list(value: Any) -> list:
    if not isinstance(value, list):
        raise DecodingError("expected a list")
    return value


def _hashable(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_hashable(v) for v in value)
    try:
        hash(value)
    except TypeError:
        raise DecodingError(f"an unhashable key {value!r:.60}") from None
    return value
