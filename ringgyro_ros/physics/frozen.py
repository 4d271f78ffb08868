"""Frozen dataclasses made from shared methods, not generated ones: the settings types' decorator.

``dataclasses.dataclass(frozen=True)`` compiles six methods from source text for every class when its
module is imported (``__init__``, ``__repr__``, ``__eq__``, ``__hash__``, ``__setattr__``,
``__delattr__``): about 0.6-0.8 ms a class here, which every process start pays for each settings type.
:func:`frozen` makes the same kind of class without compiling anything:

- it is a dataclass: ``dataclasses.fields``, ``replace``, ``asdict`` and ``is_dataclass`` work on it
  and its ``__dataclass_params__`` say frozen, eq, repr and init;
- its constructor takes the fields by position or keyword, defaults (``= value`` or
  ``dataclasses.field(default_factory=...)``) filled in, and refuses missing, repeated or unknown
  arguments with the TypeError a generated one raises; ``__post_init__`` runs if the class has one;
- instances are immutable (``dataclasses.FrozenInstanceError``), compare equal and hash by their
  compared fields (as a tuple, in declaration order) and print as a dataclass prints.

A shared constructor costs about a microsecond more per instance than a generated one: it is meant
for types built a few times per run (the settings), not for per-sample records. No ROS imports.
"""
from __future__ import annotations

import dataclasses

__all__ = ['frozen']

_MISSING = dataclasses.MISSING


def _values(obj, names):
    d = obj.__dict__
    return tuple([d[n] for n in names])


def _frozen_setattr(self, name, value):
    msg = f'cannot assign to field {name!r}'
    raise dataclasses.FrozenInstanceError(msg)


def _frozen_delattr(self, name):
    msg = f'cannot delete field {name!r}'
    raise dataclasses.FrozenInstanceError(msg)


def _make_init(cls, fields):
    names = tuple(f.name for f in fields)
    known = frozenset(names)
    defaults = tuple((f.name, f.default, f.default_factory) for f in fields
                     if f.default is not _MISSING or f.default_factory is not _MISSING)
    post_init = getattr(cls, '__post_init__', None)
    qualname = cls.__qualname__

    def __init__(self, *args, **kwargs):
        if not kwargs and len(args) == len(names):
            object.__setattr__(self, '__dict__', dict(zip(names, args)))
            if post_init is not None:
                self.__post_init__()
            return
        if len(args) > len(names):
            msg = f'{qualname}.__init__() takes {len(names) + 1} positional arguments but {len(args) + 1} were given'
            raise TypeError(msg)
        values = dict(zip(names, args))
        for key, value in kwargs.items():
            if key in values:
                msg = f"{qualname}.__init__() got multiple values for argument '{key}'"
                raise TypeError(msg)
            if key not in known:
                msg = f"{qualname}.__init__() got an unexpected keyword argument '{key}'"
                raise TypeError(msg)
            values[key] = value
        if len(values) < len(names):
            for name, default, factory in defaults:
                if name not in values:
                    values[name] = factory() if default is _MISSING else default
            missing = [n for n in names if n not in values]
            if missing:
                listed = ', '.join(repr(n) for n in missing)
                plural = 's' if len(missing) > 1 else ''
                msg = f'{qualname}.__init__() missing {len(missing)} required argument{plural}: {listed}'
                raise TypeError(msg)
        object.__setattr__(self, '__dict__', {n: values[n] for n in names})
        if post_init is not None:
            self.__post_init__()

    __init__.__qualname__ = f'{qualname}.__init__'
    return __init__


def frozen(cls):
    """``cls`` as a frozen dataclass whose methods are shared rather than generated (module docstring).

    Parameters
    ----------
    cls : type
        A class with annotated fields, as for ``dataclasses.dataclass``; ``init=False``, keyword-only and
        ``InitVar`` fields are not supported (TypeError).

    Returns
    -------
    type
        ``cls``, now a dataclass.
    """
    cls = dataclasses.dataclass(cls, init=False, repr=False, eq=False)
    fields = dataclasses.fields(cls)
    if any(not f.init or f.kw_only for f in fields) or len(cls.__dataclass_fields__) != len(fields):
        msg = f'{cls.__qualname__}: frozen() takes plain fields only (no init=False, kw_only, ClassVar or InitVar)'
        raise TypeError(msg)
    compared = tuple(f.name for f in fields if f.compare)
    hashed = tuple(f.name for f in fields if (f.compare if f.hash is None else f.hash))
    shown = tuple(f.name for f in fields if f.repr)

    def __eq__(self, other):
        if other.__class__ is self.__class__:
            return _values(self, compared) == _values(other, compared)
        return NotImplemented

    def __hash__(self):
        return hash(_values(self, hashed))

    def __repr__(self):
        d = self.__dict__
        return f'{self.__class__.__qualname__}({", ".join(f"{n}={d[n]!r}" for n in shown)})'

    own = vars(cls)
    if any(name in own for name in ('__init__', '__setattr__', '__delattr__')):
        msg = f'{cls.__qualname__}: a frozen() type has its own __init__, __setattr__ or __delattr__'
        raise TypeError(msg)
    cls.__init__ = _make_init(cls, fields)
    cls.__setattr__, cls.__delattr__ = _frozen_setattr, _frozen_delattr
    for name, method in (('__eq__', __eq__), ('__hash__', __hash__), ('__repr__', __repr__)):
        if name not in own or (name == '__hash__' and own[name] is None):   # as dataclass: the class's own win
            setattr(cls, name, method)
    params = cls.__dataclass_params__
    params.init = params.repr = params.eq = params.frozen = True
    return cls
