"""The files a command reads and the files and folders it writes, checked before it reads or
runs anything: a path that cannot be written, or an output that exists, is refused with one
line naming it (exit status 2), and nothing is created (`--force` allows overwriting); an
input given relative to the repository root (as the README writes them) is found from any
directory."""
from __future__ import annotations

import os
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be used; the message names the option and the path."""


PROJECT_ROOT = Path(__file__).resolve().parent.parent   # the repository (or install) root


def input_file(path: str | os.PathLike, option: str) -> Path:
    """An existing file to read: as given (relative to the working directory), else relative
    to the repository root (the README's examples: `--model config/actuator.yaml`), else a
    FileNotFoundError naming the option and both places looked in."""
    given = Path(path)
    if given.is_file():
        return given
    if not given.is_absolute() and (PROJECT_ROOT / given).is_file():
        return PROJECT_ROOT / given
    where = '' if given.is_absolute() else f' (nor in {PROJECT_ROOT})'
    raise FileNotFoundError(f'{option} {path}: no such file{where}')


def _first_existing_parent(path: Path) -> Path:
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _writable_parent(path: Path, option: str) -> None:
    parent = _first_existing_parent(path.absolute())
    if not parent.is_dir():
        raise OutputPathError(f'{option} {path}: {parent} is a file, not a folder')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f'{option} {path}: cannot write in {parent} (permission denied)')


def check_output_file(path: str | os.PathLike, force: bool, option: str = '--out') -> Path:
    """A file to write: not a folder, not existing unless `force`, in a folder that exists or
    can be made.  Creates nothing."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f'{option} {path}: is a folder; give a file name')
    if path.exists() and not force:
        raise OutputPathError(f'{option} {path}: exists; pass --force to overwrite it')
    _writable_parent(path, option)
    return path


def check_output_folder(path: str | os.PathLike, force: bool, option: str = '--out') -> Path:
    """A folder to write files into: not a file, empty or new unless `force`, makeable.
    Creates nothing."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f'{option} {path}: is a file, not a folder')
    if path.is_dir() and any(path.iterdir()) and not force:
        raise OutputPathError(f'{option} {path}: exists and is not empty; pass --force to '
                              'write into it')
    _writable_parent(path / 'x', option)
    return path
