"""Deterministic archives of a bundle (tar.zst, zip) and their safe extraction.

Same folder, same bytes: members sorted, fixed mtimes, owners and modes, one
zstd thread. Extraction refuses what could write outside its folder (absolute
names, ``..``, links, devices) and says which member did it.
"""

from __future__ import annotations

import io
import stat
import tarfile
import zipfile
from pathlib import Path, PurePosixPath

from affordlake.errors import AffordlakeError

# 2000-01-01T00:00:00Z: after zip's 1980 epoch, and the same in every archive.
FIXED_MTIME = 946_684_800
ZSTD_LEVEL = 10


def _members(folder: Path) -> list[Path]:
    return sorted((p for p in folder.rglob("*")), key=lambda p: p.relative_to(folder).as_posix())


def archive_suffix(kind: str) -> str:
    return "." + kind


def write_archive(folder: Path, target: Path, kind: str, top: str) -> None:
    """Write ``folder`` as ``target`` (an open temp path), members under ``top/``."""
    if kind == "tar.zst":
        _write_tar_zst(folder, target, top)
    elif kind == "zip":
        _write_zip(folder, target, top)
    else:  # pragma: no cover - argparse choices come from layout.ARCHIVES
        raise ValueError(kind)


def _tar_info(name: str, size: int, is_dir: bool) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.mtime = FIXED_MTIME
    info.uid = info.gid = 0
    info.uname = info.gname = ""
    if is_dir:
        info.type, info.mode = tarfile.DIRTYPE, 0o755
    else:
        info.size, info.mode = size, 0o644
    return info


def _write_tar_zst(folder: Path, target: Path, top: str) -> None:
    import zstandard

    compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL, threads=0, write_checksum=True)
    with (
        open(target, "wb") as raw,
        compressor.stream_writer(raw, closefd=False) as zst,
        tarfile.open(fileobj=zst, mode="w|", format=tarfile.PAX_FORMAT) as tar,
    ):
        tar.addfile(_tar_info(top, 0, True))
        for path in _members(folder):
            name = f"{top}/{path.relative_to(folder).as_posix()}"
            if path.is_dir():
                tar.addfile(_tar_info(name, 0, True))
            else:
                with open(path, "rb") as f:
                    tar.addfile(_tar_info(name, path.stat().st_size, False), f)


def _write_zip(folder: Path, target: Path, top: str) -> None:
    with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for path in _members(folder):
            name = f"{top}/{path.relative_to(folder).as_posix()}"
            if path.is_dir():
                info = zipfile.ZipInfo(name + "/", date_time=(2000, 1, 1, 0, 0, 0))
                info.external_attr = (stat.S_IFDIR | 0o755) << 16
                zf.writestr(info, b"")
                continue
            info = zipfile.ZipInfo(name, date_time=(2000, 1, 1, 0, 0, 0))
            info.external_attr = (stat.S_IFREG | 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            with open(path, "rb") as src, zf.open(info, "w") as dst:
                while chunk := src.read(1 << 20):
                    dst.write(chunk)


def archive_kind(path: Path) -> str | None:
    name = Path(path).name
    return next((k for k in ("tar.zst", "zip") if name.endswith("." + k)), None)


def unsafe_name(name: str) -> str | None:
    """Why a member or manifest name could point outside its folder (None when it cannot)."""
    pure = PurePosixPath(name)
    if name.startswith("/") or pure.is_absolute():
        return "absolute path"
    if ".." in pure.parts:
        return "path with '..'"
    return None


def extract(archive: Path, dest: Path) -> list[tuple[str, str]]:
    """Extract ``archive`` into ``dest``; return (member, problem) for members refused.

    An archive that cannot be read to its end (truncated, corrupt) raises
    AffordlakeError naming it.
    """
    kind = archive_kind(archive)
    try:
        if kind == "tar.zst":
            return _extract_tar_zst(archive, dest)
        if kind == "zip":
            return _extract_zip(archive, dest)
    except (tarfile.TarError, zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise AffordlakeError(f"{archive}: truncated or corrupt archive ({exc})") from exc
    raise AffordlakeError(f"{archive}: not a release folder or a .tar.zst/.zip archive")


def _place(dest: Path, name: str, plain: bool, is_dir: bool, refused: list) -> Path | None:
    """Where a member goes, or None (refused, with the reason, or a folder made)."""
    why = unsafe_name(name) or (None if plain else "link or special file")
    if why:
        refused.append((name, why))
        return None
    target = dest / name
    if is_dir:
        target.mkdir(parents=True, exist_ok=True)
        return None
    target.parent.mkdir(parents=True, exist_ok=True)
    return target


def _write_member(src, target: Path) -> None:
    with open(target, "wb") as out:
        while chunk := src.read(1 << 20):
            out.write(chunk)


def _extract_tar_zst(archive: Path, dest: Path) -> list[tuple[str, str]]:
    import zstandard

    refused = []
    try:
        with open(archive, "rb") as raw:
            reader = zstandard.ZstdDecompressor().stream_reader(raw, read_across_frames=True)
            data = io.BufferedReader(reader, buffer_size=1 << 20)
            with tarfile.open(fileobj=data, mode="r|") as tar:
                for member in tar:
                    plain = member.isfile() or member.isdir()
                    target = _place(dest, member.name, plain, member.isdir(), refused)
                    if target is None:
                        continue
                    _write_member(tar.extractfile(member), target)
                    if target.stat().st_size != member.size:
                        raise EOFError(f"member {member.name} ends early")
    except zstandard.ZstdError as exc:
        raise ValueError(str(exc)) from exc
    return refused


def _extract_zip(archive: Path, dest: Path) -> list[tuple[str, str]]:
    refused = []
    with zipfile.ZipFile(archive) as zf:
        for info in zf.infolist():
            plain = not stat.S_ISLNK(info.external_attr >> 16)
            target = _place(dest, info.filename, plain, info.is_dir(), refused)
            if target is None:
                continue
            with zf.open(info) as src:  # checks each member's CRC
                _write_member(src, target)
    return refused


def single_top(dest: Path) -> Path:
    """The one folder an archive of a bundle holds."""
    entries = [p for p in dest.iterdir() if not p.name.startswith(".")] if dest.is_dir() else []
    if len(entries) == 1 and entries[0].is_dir():
        return entries[0]
    raise AffordlakeError(
        f"archive holds {len(entries)} top-level entries, a release holds one folder"
    )
