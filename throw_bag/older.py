"""Messages a bag recorded under an older definition of their type, read as the
installed type: a field the recording's definition lacks is left empty, which the
contract's rule for optional fields makes "absent" (docs/contract.md), so a bag
recorded before a field existed reads as one that never used it.

The bytes are decoded with rosbags from the definition the bag itself carries (its
schema record), then copied field by field into the installed class.
"""
from __future__ import annotations

import importlib

import numpy as np


def typestore_of(type_name: str, definition: str):
    """rosbags' typestore holding type_name as `definition` (ros2msg text) defines it."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    types = get_types_from_msg(definition, type_name)
    if '/srv/' in type_name:  # rosbags files the top type under pkg/srv/msg/T
        package, _, name = type_name.split('/')
        types[type_name] = types.pop(f'{package}/srv/msg/{name}')
    store.register(types)
    return store


def _class_of(namespaced) -> type:
    module = importlib.import_module('.'.join(namespaced.namespaces))
    name = namespaced.name
    for suffix in ('_Event', '_Request', '_Response'):
        if namespaced.namespaces[-1] == 'srv' and name.endswith(suffix):
            return getattr(getattr(module, name[:-len(suffix)]), suffix[1:])
    return getattr(module, name)


def as_installed(value, cls):
    """An instance of the installed message class cls holding every field of `value`
    (a decoded message of an older definition) that cls has; the others at their
    defaults."""
    from rosidl_parser.definition import AbstractSequence, Array, NamespacedType

    msg = cls()
    for (name, _kind), slot in zip(cls.get_fields_and_field_types().items(), cls.SLOT_TYPES):
        if not hasattr(value, name):
            continue
        old = getattr(value, name)
        inner = slot.value_type if isinstance(slot, (AbstractSequence, Array)) else slot
        if isinstance(inner, NamespacedType):
            kind = _class_of(inner)
            new = [as_installed(v, kind) for v in old] if inner is not slot \
                else as_installed(old, kind)
        elif isinstance(slot, Array):
            new = np.asarray(old)
        else:
            new = old.tolist() if isinstance(old, np.ndarray) else old
        setattr(msg, name, new)
    return msg


def decoder(type_name: str, definition: str, cls):
    """data -> an instance of cls, of bytes recorded under `definition`."""
    store = typestore_of(type_name, definition)
    return lambda data: as_installed(store.deserialize_cdr(data, type_name), cls)
