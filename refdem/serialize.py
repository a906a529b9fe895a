"""Plain-JSON form of refdem's descriptions, and the canonical JSON that content keys hash.

:func:`to_jsonable` turns a description (a :class:`~refdem.materials.Material`, a
:class:`~refdem.materials.PairProperties`, a :class:`~refdem.contact.ContactModel`, a wall, a
region, a size distribution, and any nesting of them in lists, tuples and dicts) into plain
JSON values; :func:`from_jsonable` rebuilds the objects.  Objects are written as a dict with a
``"type"`` key naming the class, so the reading side knows what to build:

* a dataclass (Material, PairProperties, walls, regions, wall motions …): ``{"type": name,
  field: value, …}`` over the fields its constructor takes (private fields, starting with
  ``_``, are derived and left out); a rigid Material (E = ∞, built by
  :meth:`Material.rigid`) is ``{"type": "Material", "rigid": true, "name", "poisson_ratio"}``;
* a ContactModel: ``{"type": "ContactModel", slot: {"name": choice, "options": {…}}, …}``
  with every option of every sub-model, defaults included (the *resolved* model), so a model
  written today still means the same law after a default changes;
* an object with ``to_dict()`` (a size distribution): ``{"type": name, "data": obj.to_dict()}``,
  read back with the class's ``from_dict(data)``;
* a float that is not finite: ``{"type": "float", "value": "nan" | "inf" | "-inf"}`` (strict
  JSON has no NaN or Infinity);
* tuples and NumPy arrays become lists; NumPy scalars become Python numbers.

:func:`canonical_json` writes a JSON-able value the one way that makes equal values give
equal text: keys sorted, no spaces, floats by ``repr`` (the shortest text that reads back as
the same double), and NaN/Infinity refused (use :func:`to_jsonable` first).
:func:`content_key` is the hex SHA-256 of that text, after every float is rounded to
:data:`KEY_DIGITS` significant digits (see :func:`content_key` for why).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import numpy as np

from refdem.errors import InvalidParameterError

#: classes :func:`from_jsonable` may build, by the name written in ``"type"``; filled lazily
#: from refdem's own modules, extended with :func:`register_type`
_TYPES: dict[str, type] = {}
_LOADED = False


def register_type(cls: type) -> type:
    """Let :func:`from_jsonable` rebuild ``cls`` (a dataclass, or a class with
    ``to_dict``/``from_dict``) from its ``"type"`` name.  Usable as a decorator."""
    _TYPES[cls.__name__] = cls
    return cls


def _known_types() -> dict[str, type]:
    global _LOADED
    if not _LOADED:
        from refdem import materials, regions, walls

        for mod in (materials, regions, walls):
            for obj in vars(mod).values():
                if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == mod.__name__:
                    _TYPES.setdefault(obj.__name__, obj)
        from refdem.observables import Observables

        _TYPES.setdefault("Observables", Observables)
        for optional in ("refdem.kinematics", "refdem.distributions"):
            try:
                mod = __import__(optional, fromlist=["_"])
            except ImportError:  # a module another part of the engine adds
                continue
            for obj in vars(mod).values():
                if isinstance(obj, type) and obj.__module__ == mod.__name__ and (
                        dataclasses.is_dataclass(obj) or hasattr(obj, "from_dict")):
                    _TYPES.setdefault(obj.__name__, obj)
        _LOADED = True
    return _TYPES


# --------------------------------------------------------------------------- to JSON
def _float(x: float):
    x = float(x)
    if math.isfinite(x):
        return x
    return {"type": "float", "value": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}


def contact_model_to_jsonable(model) -> dict:
    """``{"type": "ContactModel", slot: {"name", "options"}}`` with every option resolved."""
    out = {"type": "ContactModel"}
    for slot, sm in model.submodels.items():
        out[slot] = {"name": sm.name, "options": {k: to_jsonable(v) for k, v in sm.opts.items()}}
    return out


def to_jsonable(obj):
    """Plain JSON values (dict, list, str, int, float, bool, None) describing ``obj``.

    Raises :class:`~refdem.errors.InvalidParameterError` naming the type it cannot write.
    """
    from refdem.contact.model import ContactModel
    from refdem.materials import Material, PairTable

    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, (bool, np.bool_)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        return _float(obj)
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [to_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, dict):
        bad = [k for k in obj if not isinstance(k, str)]
        if bad:
            raise InvalidParameterError(f"to_jsonable: dict keys must be strings, got {bad[:3]!r}")
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, ContactModel):
        return contact_model_to_jsonable(obj)
    if isinstance(obj, Material) and obj.is_rigid:
        return {"type": "Material", "rigid": True, "name": obj.name,
                "poisson_ratio": _float(obj.poisson_ratio)}
    if isinstance(obj, Material):
        # both moduli: the constructor takes E and derives G, which may differ from the G the
        # user gave in the last bit; reading sets the written G back (see _material)
        return {"type": "Material", "name": obj.name, "density": _float(obj.density),
                "poisson_ratio": _float(obj.poisson_ratio), "youngs_modulus": _float(obj.youngs_modulus),
                "shear_modulus": _float(obj.shear_modulus)}
    if isinstance(obj, PairTable):
        return {"type": "PairTable",
                "entries": [[list(k), to_jsonable(v)] for k, v in sorted(obj.entries.items())]}
    if hasattr(obj, "to_jsonable") and callable(obj.to_jsonable):  # an experiment, for instance
        return obj.to_jsonable()
    if hasattr(obj, "to_dict") and callable(obj.to_dict):
        # the object's own format, kept whole under "data" (its keys may include "type" too)
        return {"type": type(obj).__name__, "data": to_jsonable(obj.to_dict())}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {"type": type(obj).__name__}
        for f in dataclasses.fields(obj):
            if f.init and not f.name.startswith("_"):
                out[f.name] = to_jsonable(getattr(obj, f.name))
        return out
    raise InvalidParameterError(
        f"to_jsonable: cannot write a {type(obj).__name__}; known: numbers, strings, lists, "
        "dicts, Material, PairProperties, PairTable, ContactModel, walls, regions, dataclasses "
        "and objects with to_dict()")


# --------------------------------------------------------------------------- from JSON
def contact_model_from_jsonable(d: dict):
    from refdem.contact.model import ContactModel

    slots = {k: v for k, v in d.items() if k != "type"}
    return ContactModel(**{s: (v["name"], from_jsonable(v.get("options", {}))) for s, v in slots.items()})


def from_jsonable(data):
    """Rebuild what :func:`to_jsonable` wrote (lists stay lists: constructors that want
    tuples convert them)."""
    if isinstance(data, list):
        return [from_jsonable(v) for v in data]
    if not isinstance(data, dict):
        return data
    if "experiment" in data and "type" not in data:
        from refdem.experiments import from_dict

        return from_dict(data)
    kind = data.get("type")
    if kind is None or not isinstance(kind, str):
        return {k: from_jsonable(v) for k, v in data.items()}
    body = {k: v for k, v in data.items() if k != "type"}
    if kind == "float":
        return float(body["value"])
    if kind == "ContactModel":
        return contact_model_from_jsonable(data)
    if kind == "Material":
        return _material(body)
    if kind == "PairTable":
        from refdem.materials import PairTable

        return PairTable({tuple(k): from_jsonable(v) for k, v in body["entries"]})
    types = _known_types()
    if kind not in types:
        raise InvalidParameterError(
            f"from_jsonable: unknown type {kind!r}; known: "
            f"{sorted(types)} (refdem.serialize.register_type adds one)")
    cls = types[kind]
    if set(body) == {"data"} and hasattr(cls, "from_dict"):
        return cls.from_dict(_untag_floats(body["data"]))
    args = {k: from_jsonable(v) for k, v in body.items()}
    args = {k: tuple(v) if isinstance(v, list) else v for k, v in args.items()}
    return cls(**args)


def _untag_floats(data):
    """Only the non-finite floats back (an object's own ``to_dict`` format is otherwise left
    as it wrote it)."""
    if isinstance(data, dict):
        if data.get("type") == "float" and set(data) == {"type", "value"}:
            return float(data["value"])
        return {k: _untag_floats(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_untag_floats(v) for v in data]
    return data


def _material(body: dict):
    from refdem.materials import Material

    if body.get("rigid"):
        return Material.rigid(body["name"], poisson_ratio=from_jsonable(body["poisson_ratio"]))
    G = body.get("shear_modulus")
    m = Material(body["name"], density=from_jsonable(body["density"]),
                 poisson_ratio=from_jsonable(body["poisson_ratio"]),
                 youngs_modulus=from_jsonable(body["youngs_modulus"]))
    if G is not None:
        # 1e-8: E, ν and G each rounded to KEY_DIGITS (10) digits, as Experiment.as_keyed
        # rounds a description, agree to ~1e-9 at worst; a G that belongs to another E does not
        if not math.isclose(G, m.shear_modulus, rel_tol=1e-8):
            raise InvalidParameterError(
                f"Material {body['name']!r}: shear_modulus {G} is not E/(2(1+ν)) = {m.shear_modulus}")
        object.__setattr__(m, "shear_modulus", float(G))
    return m


# --------------------------------------------------------------------------- canonical text
def canonical_json(data) -> str:
    """The one JSON text of a JSON-able value: sorted keys, compact, floats by ``repr``."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


#: significant digits a float keeps in a content key
KEY_DIGITS = 10


def key_rounded(data):
    """``data`` (JSON-able) with every float rounded to :data:`KEY_DIGITS` significant digits;
    ints, bools, strings and the structure are kept."""
    if isinstance(data, float):
        return float(f"{data:.{KEY_DIGITS}g}")
    if isinstance(data, dict):
        return {k: key_rounded(v) for k, v in data.items()}
    if isinstance(data, list):
        return [key_rounded(v) for v in data]
    return data


def content_key(data) -> str:
    """Hex SHA-256 of :func:`canonical_json` of ``to_jsonable(data)``, floats rounded to
    :data:`KEY_DIGITS` (10) significant digits.

    Why round: a key must name the same run on every machine that asks for it.  The values a
    calibration proposes come out of linear algebra (a Levenberg–Marquardt step solved by
    LAPACK), and LAPACK/BLAS builds pick different instruction paths on different CPUs, so one
    step gives 1.068841802489231 on one machine and 1.0688418024892312 on another.  Hashed at
    full precision those are two runs, and a store of finished runs made on the first machine
    is useless for a replay on the second.  Ten digits is far finer than any physical input is
    known (a friction coefficient to 1e-10) and far coarser than those last-bit differences
    (~1e-16 relative); a value straddling a rounding boundary — the only way the two machines
    still disagree — has a chance of about 1e-6 per value.  Two experiments whose inputs
    agree to ten digits therefore share one key, and a DEM run is chaotic in its inputs' last
    bits, so :meth:`refdem.experiments.Experiment.run` computes the experiment with its
    arguments rounded the same way (``Experiment.as_keyed``): the result stored under a key
    is then the key's own, not that of whichever spelling asked first.
    """
    return hashlib.sha256(canonical_json(key_rounded(to_jsonable(data))).encode("utf-8")).hexdigest()
