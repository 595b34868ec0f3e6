"""Where the public data this project tests on lives: `data/` at the repository root
(see data/README.md for provenance and data/SHA256SUMS for checksums)."""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

DATA_DIR = Path(os.environ.get('RTHS_DATA_DIR',
                               Path(__file__).resolve().parent.parent / 'data'))


def data_file(*parts: str) -> Path:
    """Path of a file under DATA_DIR; a missing file is a clear FileNotFoundError."""
    path = DATA_DIR.joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f'{path}: not found (the public data folder is {DATA_DIR}; '
                                'see data/README.md)')
    return path


def checksum_mismatches() -> list[str]:
    """Files whose SHA-256 differs from data/SHA256SUMS (or that are missing)."""
    bad = []
    for line in (DATA_DIR / 'SHA256SUMS').read_text().splitlines():
        digest, name = line.split(maxsplit=1)
        path = DATA_DIR / name
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            bad.append(name)
    return bad
