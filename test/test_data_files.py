"""The public data in data/ is what its provenance says: every listed file present, with its
checksum, and every file there listed."""
from rths_nodes.data_files import DATA_DIR, checksum_mismatches


def test_every_data_file_matches_its_checksum():
    assert checksum_mismatches() == []


def test_every_data_file_is_listed():
    listed = {line.split(maxsplit=1)[1].removeprefix('./')
              for line in (DATA_DIR / 'SHA256SUMS').read_text().splitlines()}
    present = {str(p.relative_to(DATA_DIR)) for p in DATA_DIR.rglob('*') if p.is_file()
               and p.name not in ('README.md', 'SHA256SUMS')}
    assert present == listed
