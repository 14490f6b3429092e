"""Shard files and the per-category manifest of a rendered data set.

Layout (WebDataset-compatible)::

    DATA/{category}/shard-000000.tar    {key}.jpg, {key}.json[, {key}.mask.png] per sample
    DATA/{category}/manifest.json

Shard k holds samples [k * shard_size, (k + 1) * shard_size) in order; keys are
``{category}_{index:08d}``. Tars are plain USTAR with fixed headers (mtime 0, uid 0,
mode 0644), so the same samples give the same bytes, and every member's header is
512 bytes: the manifest records each member's data offset and size for random
access without unpacking.

Writes are atomic: a shard is written to ``shard-NNNNNN.tar.tmp`` and renamed; the
manifest likewise. A job killed at any moment leaves only complete shards (and
perhaps a ``.tmp`` that the next run deletes).
"""
from __future__ import annotations

import io
import json
import os
import tarfile
from pathlib import Path

MANIFEST = "manifest.json"
FORMAT_VERSION = 1


def shard_name(k: int) -> str:
    return f"shard-{k:06d}.tar"


def sample_key(category: str, index: int) -> str:
    return f"{category}_{index:08d}"


def pack_shard(samples: list[tuple[str, dict[str, bytes]]]) -> tuple[bytes, list[list]]:
    """Tar bytes of ``samples`` [(key, {ext: bytes})] and the member index
    [[member name, data offset, size], ...] (offsets from the start of the tar)."""
    buf = io.BytesIO()
    members = []
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.USTAR_FORMAT) as tar:
        for key, files in samples:
            for ext in sorted(files):
                data = files[ext]
                name = f"{key}.{ext}"
                info = tarfile.TarInfo(name)
                info.size, info.mtime, info.mode = len(data), 0, 0o644
                info.uid = info.gid = 0
                info.uname = info.gname = ""
                header_at = tar.offset
                tar.addfile(info, io.BytesIO(data))
                members.append([name, header_at + 512, len(data)])
    return buf.getvalue(), members


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file, fsync and rename."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_manifest(folder: Path) -> dict | None:
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RuntimeError(f"{path}: unreadable manifest ({exc}); move it away to start this category afresh") from None


def write_manifest(folder: Path, manifest: dict) -> None:
    write_atomic(Path(folder) / MANIFEST, (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode())


def read_member(folder: Path, shard: dict, name: str) -> bytes:
    """One member's bytes by the manifest's offsets (no unpacking)."""
    for member, offset, size in shard["members"]:
        if member == name:
            with open(Path(folder) / shard["file"], "rb") as f:
                f.seek(offset)
                return f.read(size)
    raise KeyError(f"{name} is not in {shard['file']}")
