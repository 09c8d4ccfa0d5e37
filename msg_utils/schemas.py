"""What rosbag2 writes beside each topic: the message definition and the type hash.

Definitions are read from the installed interface files (`share/<pkg>/msg/*.msg`,
found through the ament index) and concatenated with their dependencies, depth
first, each once, as rosbag2 does for the `ros2msg` schema encoding.

Service events (`<pkg>/srv/<Srv>_Event`) get the definition of the event message
itself (info, request[<=1], response[<=1]), spelled out from the .srv file. rosbag2
stores the .srv text there instead, which readers such as rosbags and Foxglove
cannot turn into a decoder; the CDR bytes are the same either way.
"""
from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

SEPARATOR = '=' * 80
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
EVENT_SUFFIX = '_Event'


class UnknownType(LookupError):
    pass


def split_type(type_name: str) -> tuple[str, str, str]:
    """'pkg/msg/Type' -> ('pkg', 'msg', 'Type')."""
    parts = type_name.split('/')
    if len(parts) != 3:
        raise UnknownType(f'{type_name!r} is not of the form package/msg/Type')
    return parts[0], parts[1], parts[2]


@lru_cache(maxsize=None)
def share_dir(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError):
        raise UnknownType(f'interface package {package!r} is not installed') from None


def _read(path: Path) -> str:
    try:
        return path.read_text()
    except OSError:
        raise UnknownType(f'no interface file {path}') from None


def _srv_parts(package: str, service: str) -> tuple[str, str]:
    request, _, response = _read(share_dir(package) / 'srv' / f'{service}.srv').partition('\n---')
    return request.rstrip('\n') + '\n', response.lstrip('\n')


@lru_cache(maxsize=None)
def own_text(package: str, kind: str, name: str) -> str:
    """The definition text of one type, without its dependencies."""
    if kind == 'srv':
        for suffix, index in (('_Request', 0), ('_Response', 1)):
            if name.endswith(suffix):
                return _srv_parts(package, name[:-len(suffix)])[index]
        if name.endswith(EVENT_SUFFIX):
            base = name[:-len(EVENT_SUFFIX)]
            # Fully qualified, so readers resolve them to the MSG: sections below
            # rather than to a path under .../srv/.
            return (f'service_msgs/ServiceEventInfo info\n'
                    f'{package}/{base}_Request[<=1] request\n'
                    f'{package}/{base}_Response[<=1] response\n')
        raise UnknownType(f'{package}/srv/{name} is a service, not a message type')
    return _read(share_dir(package) / kind / f'{name}.msg')


def _field_types(text: str, package: str):
    """(package, name) of each non-primitive field type in a definition, in order."""
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        type_token, _, rest = line.partition(' ')
        if re.match(r'^\s*\w+\s*=', rest):
            continue  # a constant: TYPE NAME=value
        base = re.sub(r'\[.*\]$', '', type_token)
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES:
            continue
        if base == 'Header':
            yield 'std_msgs', 'Header'
        elif '/' in base:
            pkg, _, name = base.rpartition('/')
            yield pkg.split('/')[0], name
        else:
            yield package, base


def _kind_of(name: str, parent_kind: str) -> str:
    if parent_kind == 'srv' and (name.endswith('_Request') or name.endswith('_Response')):
        return 'srv'
    return 'msg'


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The ros2msg schema text of a type: its own text, then each dependency once."""
    package, kind, name = split_type(type_name)
    text = own_text(package, kind, name)
    seen = set()
    parts = [text.rstrip('\n')]

    def add_deps(definition: str, pkg: str, parent_kind: str):
        for dep_pkg, dep_name in _field_types(definition, pkg):
            if (dep_pkg, dep_name) in seen:
                continue
            seen.add((dep_pkg, dep_name))
            dep_kind = _kind_of(dep_name, parent_kind)
            dep_text = own_text(dep_pkg, dep_kind, dep_name)
            parts.append(f'{SEPARATOR}\nMSG: {dep_pkg}/{dep_name}\n{dep_text.rstrip(chr(10))}')
            add_deps(dep_text, dep_pkg, dep_kind)

    add_deps(text, package, kind)
    return '\n'.join(parts) + '\n'


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash from the installed .json type description ('' if unknown)."""
    package, kind, name = split_type(type_name)
    stem = name
    if kind == 'srv':
        for suffix in (EVENT_SUFFIX, '_Request', '_Response'):
            if name.endswith(suffix):
                stem = name[:-len(suffix)]
    try:
        data = json.loads(_read(share_dir(package) / kind / f'{stem}.json'))
    except (UnknownType, ValueError):
        return ''
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == type_name:
            return entry.get('hash_string', '')
    return ''


def message_class(type_name: str):
    """The Python class of 'pkg/msg/Type' (or 'pkg/srv/Srv_Event')."""
    import importlib

    package, kind, name = type_name.split('/')
    module = importlib.import_module(f'{package}.{kind}')
    for suffix in ('_Event', '_Request', '_Response'):
        if kind == 'srv' and name.endswith(suffix):
            return getattr(getattr(module, name[:-len(suffix)]), suffix[1:])
    return getattr(module, name)
