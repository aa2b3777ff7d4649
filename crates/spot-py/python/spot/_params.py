"""Parameter classes, one per method, generated from the Rust core at import time.

The fields, their nesting and their default values are read from the core's
``MethodConfig::default_for(kind)`` (through serde), so they are the Rust
``Default`` values bit for bit and can never drift from them. Every change goes
back through the core (``MethodConfig::with_overrides`` + ``validate``): unknown
keys, wrong types and invalid values are reported with the core's messages, as
:class:`spot.UnknownParameterError` / :class:`spot.InvalidParameterError`.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Mapping
from typing import Any, ClassVar, Dict, Iterator, List, Optional, Tuple, Type

from . import _native
from .errors import InvalidParameterError, ParameterError

__all__ = ["Params", "ParamGroup", "params_class", "PARAMS"]


def _camel(method: str) -> str:
    return "".join(part.capitalize() for part in method.replace("_", "-").split("-")) + "Params"


def _lookup(tree: Any, key: str) -> Any:
    node = tree
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _plain(value: Any) -> Any:
    if isinstance(value, (Params, ParamGroup)):
        return value.to_dict()
    return value


def _flatten_into(tree: dict, key: str, value: Any, out: List[Tuple[str, Any]]) -> None:
    value = _plain(value)
    node = _lookup(tree, key)
    # A dict whose keys all exist in the current sub-tree is a partial update of
    # a struct: recurse to its leaves so the other fields keep their values. Any
    # other dict (e.g. another variant of an enum such as canny.scale) replaces
    # the sub-tree whole, and the core checks it.
    if isinstance(value, Mapping) and isinstance(node, dict) and value and all(k in node for k in value):
        for k, v in value.items():
            _flatten_into(tree, f"{key}.{k}", v, out)
    else:
        out.append((key, value))


def flatten_overrides(tree: dict, overrides: Mapping) -> List[Tuple[str, Any]]:
    """``{key: value}`` (keys plain, dotted ``"a.b"`` or ``a__b``) → dotted leaf pairs."""
    out: List[Tuple[str, Any]] = []
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise TypeError(f"parameter keys must be strings, got {key!r}")
        _flatten_into(tree, key.replace("__", "."), value, out)
    return out


def _diff(base: Any, new: Any) -> Any:
    """The parts of ``new`` that differ from ``base`` (nested dicts), or ``None``."""
    if isinstance(base, dict) and isinstance(new, dict) and base.keys() == new.keys():
        out = {}
        for k in new:
            d = _diff(base[k], new[k])
            if d is not _SAME:
                out[k] = d
        return out if out else _SAME
    return _SAME if _same(base, new) else new


_SAME = object()


def _same(a: Any, b: Any) -> bool:
    return type(a) is type(b) and a == b


def _leaves(tree: Any, prefix: str = "") -> Iterator[Tuple[str, Any]]:
    if isinstance(tree, dict) and tree:
        for k, v in tree.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else k)
    elif prefix:
        yield prefix, tree


class ParamGroup:
    """A nested group of parameters (a Rust sub-struct or enum value), a live view
    into its :class:`Params`: reading and assigning attributes reads and changes
    the parent."""

    __slots__ = ("_root", "_path")

    def __init__(self, root: "Params", path: str) -> None:
        object.__setattr__(self, "_root", root)
        object.__setattr__(self, "_path", path)

    def _tree(self) -> dict:
        return _lookup(self._root._tree, self._path)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return self._root[f"{self._path}.{name}"]

    def __setattr__(self, name: str, value: Any) -> None:
        self._root[f"{self._path}.{name}"] = value

    def __getitem__(self, key: str) -> Any:
        return self._root[f"{self._path}.{key}"]

    def __setitem__(self, key: str, value: Any) -> None:
        self._root[f"{self._path}.{key}"] = value

    def __dir__(self) -> List[str]:
        return sorted(set(self._tree()) | {"to_dict", "keys"})

    def keys(self) -> List[str]:
        """The field names of this group."""
        return list(self._tree())

    def to_dict(self) -> dict:
        """The group as a nested dict (a copy)."""
        return json.loads(json.dumps(self._tree()))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ParamGroup):
            return self._tree() == other._tree()
        if isinstance(other, Mapping):
            return self._tree() == dict(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(self._tree())


class Params:
    """Base class of the per-method parameter classes (:class:`spot.AdaptiveParams`, ...).

    Construct with keyword arguments; nested groups take dicts (merged into the
    defaults), and any dotted key of :meth:`keys` works too, as
    ``GaussParams(**{"detector.threshold.sigma": 5})`` or
    ``GaussParams(detector__threshold__sigma=5)``. Attributes read and assign the
    fields (``p.detector.threshold.sigma = 5``); every change is validated by the
    core and an invalid one leaves the object unchanged.
    """

    __slots__ = ("_config", "_tree_cache")
    method: ClassVar[str] = ""
    description: ClassVar[str] = ""
    _defaults: ClassVar[dict] = {}

    def __init__(self, **overrides: Any) -> None:
        if type(self) is Params:
            raise TypeError("Params is abstract: use a method's class, e.g. spot.GaussParams or spot.params_class('gauss')")
        config = _default_config(self.method)
        if overrides:
            config = config.with_overrides(flatten_overrides(config.tree(), overrides))
        self._set_config(config)

    # -- construction -----------------------------------------------------------------

    def _set_config(self, config: "_native.Config") -> None:
        object.__setattr__(self, "_config", config)
        object.__setattr__(self, "_tree_cache", config.tree())

    @classmethod
    def _from_config(cls, config: "_native.Config") -> "Params":
        obj = cls.__new__(cls)
        obj._set_config(config)
        return obj

    @classmethod
    def paper_exact(cls) -> "Params":
        """The paper-as-printed preset (``Params::paper_exact()`` in the core); for
        methods not taken from a paper, the defaults."""
        return cls._from_config(_native.Config.paper_exact(cls.method))

    @classmethod
    def from_dict(cls, d: Mapping) -> "Params":
        """From a (partial) nested dict, or the ``{"method": ..., "params": {...}}``
        form that ``spot params`` prints and ``spot detect --params`` reads. Keys
        left out keep their defaults; unknown keys raise
        :class:`spot.UnknownParameterError`."""
        if not isinstance(d, Mapping):
            raise TypeError(f"from_dict expects a dict, got {type(d).__name__}")
        if "method" in d and "params" in d and set(d) == {"method", "params"}:
            method = _native.method_name(str(d["method"]))
            if method != cls.method and {method, cls.method} != {"fpga", "fpga-fixed"}:
                raise ParameterError(
                    f"these parameters are for method {method!r}, not {cls.method!r}: use {params_class(method).__name__}.from_dict"
                )
            d = d["params"]
        return cls(**dict(d))

    @classmethod
    def from_json(cls, text: str) -> "Params":
        """From JSON text (see :meth:`from_dict`)."""
        return cls.from_dict(json.loads(text))

    # -- access -----------------------------------------------------------------------

    @property
    def _tree(self) -> dict:
        return self._tree_cache

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        tree = self._tree
        if name in tree:
            return self[name]
        raise AttributeError(
            f"{type(self).__name__} has no field {name!r}; fields: {', '.join(tree)}"
        )

    def __setattr__(self, name: str, value: Any) -> None:
        if name.startswith("_"):
            raise AttributeError(f"cannot set private attribute {name!r}")
        self[name] = value

    def __getitem__(self, key: str) -> Any:
        key = key.replace("__", ".")
        node = _lookup(self._tree, key)
        if node is None and not self._has(key):
            # Let the core produce the error that lists the valid keys.
            self._config.with_overrides([(key, None)])
        if isinstance(node, dict):
            return ParamGroup(self, key)
        return node

    def __setitem__(self, key: str, value: Any) -> None:
        self._set_config(self._config.with_overrides(flatten_overrides(self._tree, {key: value})))

    def _has(self, key: str) -> bool:
        node: Any = self._tree
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                return False
            node = node[part]
        return True

    def __dir__(self) -> List[str]:
        return sorted(set(self._tree) | set(dir(type(self))))

    def keys(self) -> List[str]:
        """Every dotted key these parameters accept (as ``spot params --keys`` lists them)."""
        return list(self._config.keys())

    def replace(self, **overrides: Any) -> "Params":
        """A copy with ``overrides`` applied (same rules as the constructor)."""
        config = self._config.with_overrides(flatten_overrides(self._tree, overrides))
        return type(self)._from_config(config)

    def copy(self) -> "Params":
        """An independent copy."""
        return type(self)._from_config(self._config)

    def validate(self) -> None:
        """Checks every parameter with the core (an object built by this class is
        always valid; this is for symmetry with the Rust API)."""
        self._config.validate()

    def to_dict(self) -> dict:
        """The parameters as a nested dict (a copy), the ``params`` part of ``spot params``."""
        return json.loads(json.dumps(self._tree))

    def to_json(self, indent: bool = True) -> str:
        """``{"method": ..., "params": {...}}``, the format ``spot detect --params`` reads."""
        return self._config.to_json(indent)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Params):
            return self.method == other.method and self._tree == other._tree
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __reduce__(self):
        return (_rebuild, (self.method, self.to_dict()))

    def __repr__(self) -> str:
        diff = _diff(type(self)._defaults, self._tree)
        args = "" if diff is _SAME else ", ".join(f"{k}={v!r}" for k, v in diff.items())
        return f"{type(self).__name__}({args})"

    def __str__(self) -> str:
        defaults = dict(_leaves(type(self)._defaults))
        lines = [f"{type(self).__name__} (method {self.method!r}; * = changed from the default)"]
        for k, v in _leaves(self._tree):
            mark = " " if k in defaults and _same(defaults[k], v) else "*"
            lines.append(f" {mark} {k} = {v!r}")
        return "\n".join(lines)


def _rebuild(method: str, tree: dict) -> Params:
    return params_class(method).from_dict(tree)


_DEFAULT_CONFIGS: Dict[str, "_native.Config"] = {}


def _default_config(method: str) -> "_native.Config":
    config = _DEFAULT_CONFIGS.get(method)
    if config is None:
        config = _native.Config.default(method)
        _DEFAULT_CONFIGS[method] = config
    return config


def _make_class(method: str, description: str) -> Type[Params]:
    defaults = _native.Config.default(method).tree()
    paper = _native.Config.paper_exact(method).tree()
    name = _camel(method)
    fields = "\n".join(f"    {k} = {v!r}" for k, v in _leaves(defaults))
    paper_diff = _diff(defaults, paper)
    paper_note = (
        "``paper_exact()`` equals the defaults (the method is not from a paper)."
        if paper_diff is _SAME
        else "``paper_exact()`` differs from the defaults in: "
        + ", ".join(k for k, _ in _leaves(paper_diff if isinstance(paper_diff, dict) else {}))
        + "."
    )
    doc = (
        f"Parameters of method ``{method!r}``: {description}.\n\n"
        f"Mirrors the Rust core's parameter struct field by field; the defaults below are\n"
        f"read from the core (``MethodConfig::default_for``), so they are identical to it.\n"
        f"Units and the paper's equation of each field are documented on the Rust struct\n"
        f"(``cargo doc -p spot-core``). {paper_note}\n\n"
        f"Fields (dotted keys and defaults):\n\n{fields}\n"
    )

    def __init__(self, **overrides: Any) -> None:
        Params.__init__(self, **overrides)

    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_ONLY)]
    params += [inspect.Parameter(k, inspect.Parameter.KEYWORD_ONLY, default=v) for k, v in defaults.items()]
    params.append(inspect.Parameter("overrides", inspect.Parameter.VAR_KEYWORD))
    __init__.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    __init__.__doc__ = (
        f"Keyword-only; every field defaults to the core's value. Nested groups take dicts\n"
        f"(merged into the defaults); ``**overrides`` takes dotted keys (``\"a.b\"`` or ``a__b``)."
    )
    __init__.__qualname__ = f"{name}.__init__"
    cls = type(
        name,
        (Params,),
        {
            "__slots__": (),
            "__doc__": doc,
            "__init__": __init__,
            "__module__": "spot",
            "method": method,
            "description": description,
            "_defaults": defaults,
        },
    )
    return cls


PARAMS: Dict[str, Type[Params]] = {m: _make_class(m, d) for m, d in _native.methods()}


def params_class(method: str) -> Type[Params]:
    """The parameter class of a method name (``"fpga_fixed"`` is accepted for ``"fpga-fixed"``)."""
    return PARAMS[_native.method_name(method)]


def resolve(method: Optional[str], params: Any, overrides: Mapping) -> "_native.Config":
    """The native configuration for ``detect``-style arguments."""
    name = _native.method_name(method) if method is not None else None
    if params is None:
        config = _default_config(name or "auto")
    elif isinstance(params, Params):
        if name is None or name == params.method:
            config = params._config
        elif {name, params.method} == {"fpga", "fpga-fixed"}:
            # One parameter struct, two arithmetics.
            config = _native.Config.from_tree(name, params._tree)
        else:
            raise ParameterError(
                f"method={name!r} but params is {type(params).__name__} (method {params.method!r}); "
                f"pass {params_class(name).__name__}(...) or leave method out"
            )
    elif isinstance(params, Mapping):
        if "method" in params and "params" in params and set(params) == {"method", "params"}:
            cls = params_class(name or str(params["method"]))
        else:
            cls = params_class(name or "auto")
        config = cls.from_dict(params)._config
    elif isinstance(params, _native.Config):
        config = params
    else:
        raise TypeError(
            f"params must be a spot parameter object (e.g. spot.GaussParams()), a dict or None, not {type(params).__name__}"
        )
    if overrides:
        tree = config.tree()
        overrides = dict(overrides)
        saturation = _MISSING
        if "saturation" in overrides and "saturation" not in tree:
            # The CLI's --saturation: set wherever the method keeps it
            # (stream.saturation for the FPGA path, pipeline.saturation for zernike).
            saturation = overrides.pop("saturation")
        if overrides:
            config = config.with_overrides(flatten_overrides(tree, overrides))
        if saturation is not _MISSING:
            config = config.with_saturation(_saturation(saturation))
    return config


_MISSING = object()


def _saturation(value: Any) -> Optional[int]:
    if value is None:
        return None
    try:
        v = int(value.__index__())
    except (AttributeError, TypeError):
        v = -1
    if not 0 <= v < 2**32:
        raise InvalidParameterError(
            f"invalid parameter `saturation` = {value!r}: None (the storage maximum) or an integer grey level >= 0"
        )
    return v
