"""Message definitions as rosbag2 stores them in MCAP: the type's .msg text followed by each
dependency's, separated by a line of 80 '=' and 'MSG: package/Type' (schema encoding
'ros2msg')."""
from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
SEPARATOR = '=' * 80


def _msg_path(type_name: str) -> Path:
    package, _, name = type_name.split('/')
    return Path(get_package_share_directory(package)) / 'msg' / f'{name}.msg'


def _dependencies(type_name: str, text: str) -> list[str]:
    package = type_name.split('/')[0]
    found = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or '=' in tokens[1]:
            continue                                   # a constant
        base = re.sub(r'\[.*\]$', '', tokens[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES:
            continue
        if '/' not in base:
            base = f'{package}/{base}'
        pkg, name = base.split('/')[0], base.split('/')[-1]
        found.append(f'{pkg}/msg/{name}')
    return found


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """Full ros2msg schema text of 'package/msg/Type' with its dependencies, depth first."""
    text = _msg_path(type_name).read_text()
    seen: list[str] = []

    def visit(name: str, body: str):
        for dep in _dependencies(name, body):
            if dep not in seen:
                seen.append(dep)
                visit(dep, _msg_path(dep).read_text())

    visit(type_name, text)
    parts = [text.rstrip('\n')]
    for dep in seen:
        package, _, name = dep.split('/')
        parts.append(f'{SEPARATOR}\nMSG: {package}/{name}\n'
                     + _msg_path(dep).read_text().rstrip('\n'))
    return '\n'.join(parts) + '\n'
